//! What the benchmark reports: the figures ([`BenchReport`], [`PassTiming`]) and their text
//! summary.

use serde::Serialize;

use super::config::BenchConfig;

/// One forward / forward+backward measurement.
#[derive(Debug, Clone, Serialize)]
pub struct PassTiming {
    pub model: String,
    pub enc_len: usize,
    pub steps: usize,
    pub batch: usize,
    pub forward_ms_per_traj: f64,
    pub forward_backward_ms_per_traj: f64,
    /// Matrix-product GFLOP/s over the whole forward+backward pass (elementwise work included
    /// in the time, not in the count).
    pub gflops: f64,
}

/// Everything `aggrevated bench nn` reports.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub config: BenchConfig,
    pub threads: usize,
    pub seq2seq_params: usize,
    pub mlp_params: usize,
    pub passes: Vec<PassTiming>,
    /// STACK.md's reference LSTM (input 300, hidden 64, 20 steps, batch 16): forward+backward
    /// of the summed gradient, and of the 16 per-example gradients (rows of S) in one pass.
    pub reference_lstm_ms: f64,
    pub reference_lstm_per_example_ms: f64,
    /// Per-trajectory score vectors for K trajectories (forward + one per-episode backward).
    pub seq2seq_scores_ms: f64,
    pub mlp_scores_ms: f64,
    /// Plain CG (`cg_iters` iterations, two passes over S each).
    pub seq2seq_cg_ms: f64,
    /// CG's iterates in the span of g and the scores (one Gram product, then O(K^2) per iteration).
    pub seq2seq_cg_gram_ms: f64,
    pub seq2seq_woodbury_ms: f64,
    pub mlp_cg_ms: f64,
    pub mlp_cg_gram_ms: f64,
    pub mlp_woodbury_ms: f64,
    /// One parsing training iteration (K rollouts stepped synchronously, batched forward,
    /// one backward for the Eq. 7 gradient and the K score vectors, Woodbury natural step).
    pub seq2seq_iteration_ms: f64,
    /// Medians of its phases: rollouts (encoder + stepped decoder + sampling), one forward and
    /// one backward for the gradient and the score vectors, the natural-gradient solve.
    pub iteration_rollout_ms: f64,
    pub iteration_gradients_ms: f64,
    pub iteration_solve_ms: f64,
    /// The same iteration with the paper's plain CG solve (`cg_iters` iterations).
    pub seq2seq_iteration_cg_ms: f64,
    /// The same with CG in the span of the scores (same iterates as plain CG).
    pub seq2seq_iteration_cg_gram_ms: f64,
    /// The Woodbury iteration with the bilstm policy: the same seq2seq with a backward encoder,
    /// its decoder reading both encoders at `bilstm_pointers` positions per step.
    pub bilstm_iteration_ms: f64,
    pub bilstm_params: usize,
    pub bilstm_pointers: usize,
    /// LSTM matrix-product GFLOP/s in the seq2seq forward+backward at batch K.
    pub gflops: f64,
    /// The convolutional recognizer's network at its minibatch.
    pub recognizer_conv: super::ConvTiming,
    /// Measured single-thread sgemm rate on 1024^3 (same kernel): the practical peak of one core.
    pub peak_gflops_measured: f64,
    /// The same product through `nn::gemm` (split over the threads) at `threads`: the peak that
    /// the passes above, measured at that thread count, compare with.
    pub peak_gflops_measured_threads: f64,
    /// cores x GHz x f32 FLOP/cycle (2 FMA units x SIMD lanes x 2), from /proc/cpuinfo.
    pub peak_gflops_theoretical: Option<f64>,
    pub peak_note: String,
}

impl BenchReport {
    /// A human-readable summary.
    pub fn text(&self) -> String {
        let mut s = format!(
            "nn benchmark (medians of {} runs, {} rayon threads)\nseq2seq: {} parameters (input {}, hidden {}); mlp: {} parameters (hidden {})\n\n",
            self.config.repeats, self.threads, self.seq2seq_params, self.config.input_dim, self.config.hidden, self.mlp_params, self.config.mlp_hidden
        );
        s += "model    enc  steps batch  fwd ms/traj  fwd+bwd ms/traj  GFLOP/s\n";
        for p in &self.passes {
            s += &format!(
                "{:<8} {:>4} {:>6} {:>5} {:>12.3} {:>16.3} {:>8.1}\n",
                p.model,
                p.enc_len,
                p.steps,
                p.batch,
                p.forward_ms_per_traj,
                p.forward_backward_ms_per_traj,
                p.gflops
            );
        }
        s += &format!(
            "\nreference LSTM (input 300, hidden 64, 20 steps, batch 16): fwd+bwd {:.2} ms, with the 16 per-example gradients {:.2} ms\n",
            self.reference_lstm_ms, self.reference_lstm_per_example_ms
        );
        s += &format!(
            "K = {} score vectors: seq2seq {:.1} ms, mlp {:.1} ms\n\
             solves, seq2seq / mlp: CG ({} it) {:.1} / {:.1} ms, CG in the score span {:.1} / {:.1} ms, Woodbury {:.1} / {:.1} ms\n",
            self.config.k,
            self.seq2seq_scores_ms,
            self.mlp_scores_ms,
            self.config.cg_iters,
            self.seq2seq_cg_ms,
            self.mlp_cg_ms,
            self.seq2seq_cg_gram_ms,
            self.mlp_cg_gram_ms,
            self.seq2seq_woodbury_ms,
            self.mlp_woodbury_ms
        );
        s += &format!(
            "training iteration (K = {}, ~{} symbols): {:.1} ms with Woodbury \
             (rollouts {:.1}, gradients + scores {:.1}, solve {:.1}); {:.1} ms with plain CG, {:.1} ms with CG in the score span\n",
            self.config.k,
            self.config.symbols,
            self.seq2seq_iteration_ms,
            self.iteration_rollout_ms,
            self.iteration_gradients_ms,
            self.iteration_solve_ms,
            self.seq2seq_iteration_cg_ms,
            self.seq2seq_iteration_cg_gram_ms
        );
        s += &format!(
            "bilstm training iteration ({} parameters, {} pointed items): {:.1} ms with Woodbury\n",
            self.bilstm_params, self.bilstm_pointers, self.bilstm_iteration_ms
        );
        let c = &self.recognizer_conv;
        s += &format!(
            "conv recognizer ({} parameters, batch {}): forward {:.1} ms, forward+backward {:.1} ms ({:.1} GFLOP/s)\n",
            c.params, c.batch, c.forward_ms, c.forward_backward_ms, c.gflops
        );
        s += &format!(
            "LSTM products: {:.1} GFLOP/s ({:.0}% of {:.1} measured on {} threads); peak of one core: {:.1} GFLOP/s measured, {} theoretical\n({})\n",
            self.gflops,
            100.0 * self.gflops / self.peak_gflops_measured_threads,
            self.peak_gflops_measured_threads,
            self.threads,
            self.peak_gflops_measured,
            self.peak_gflops_theoretical.map_or("?".into(), |v| format!("{v:.0}")),
            self.peak_note
        );
        s
    }
}
