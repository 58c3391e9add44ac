//! The benchmark code runs end to end (at tiny sizes) and reports the keys the CLI promises.

use aggrevated::bench::nn::{run, BenchConfig};

#[test]
fn smoke_benchmark_reports_every_figure() {
    let r = run(&BenchConfig::smoke()).unwrap();
    let v = serde_json::to_value(&r).unwrap();
    for key in [
        "seq2seq_iteration_ms",
        "bilstm_iteration_ms",
        "gflops",
        "seq2seq_scores_ms",
        "seq2seq_cg_ms",
        "seq2seq_woodbury_ms",
        "peak_gflops_measured",
        "peak_gflops_measured_threads",
    ] {
        let x = v[key].as_f64().unwrap_or_else(|| panic!("{key} missing"));
        assert!(x.is_finite() && x > 0.0, "{key} = {x}");
    }
    // One seq2seq row per (length, batch) and one MLP row per batch.
    assert_eq!(r.passes.len(), 2 + 2);
    assert!(r.text().contains("training iteration"));
    assert!(r.text().contains("conv recognizer"));
    let c = &r.recognizer_conv;
    assert!(c.forward_backward_ms > 0.0 && c.gflops.is_finite() && c.gflops > 0.0);
    assert!(
        r.bilstm_params > r.seq2seq_params,
        "the backward encoder and wider decoder"
    );
    let mut bad = BenchConfig::smoke();
    bad.k = 0;
    assert!(run(&bad).is_err());
}
