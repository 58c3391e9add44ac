//! SGD, Adam and clipping.

use aggrevated::nn::optim::{clip_grad_norm, l2_norm};
use aggrevated::nn::*;

#[test]
fn sgd_step_and_momentum() {
    let mut o = SgdConfig {
        lr: 0.1,
        momentum: 0.5,
        clip_norm: None,
    }
    .build(2)
    .unwrap();
    let mut p = vec![1.0f32, -1.0];
    o.step(&mut p, &[1.0, 2.0]).unwrap();
    assert_eq!(p, vec![0.9, -1.2]);
    o.step(&mut p, &[1.0, 2.0]).unwrap(); // velocity 1.5, 3.0
    assert!((p[0] - 0.75).abs() < 1e-6 && (p[1] + 1.5).abs() < 1e-6);
}

#[test]
fn adam_first_step_is_lr_times_sign_and_it_minimises_a_quadratic() {
    let cfg = AdamConfig {
        lr: 0.01,
        ..AdamConfig::default()
    };
    let mut o = cfg.build(3).unwrap();
    let mut p = vec![0.0f32; 3];
    o.step(&mut p, &[4.0, -0.001, 0.0]).unwrap();
    // Bias correction makes the first step lr * g / (|g| + eps).
    assert!((p[0] + 0.01).abs() < 1e-7);
    assert!((p[1] - 0.01 * 0.001 / (0.001 + 1e-8)).abs() < 1e-7);
    assert_eq!(p[2], 0.0);
    // f(x) = sum (x - t)^2 with curvature spread over 100x.
    let target = [3.0f32, -2.0, 0.5];
    let curv = [1.0f32, 10.0, 100.0];
    let mut o = AdamConfig {
        lr: 0.05,
        ..AdamConfig::default()
    }
    .build(3)
    .unwrap();
    let mut x = vec![0.0f32; 3];
    for _ in 0..3000 {
        let g: Vec<f32> = (0..3).map(|i| 2.0 * curv[i] * (x[i] - target[i])).collect();
        o.step(&mut x, &g).unwrap();
    }
    for i in 0..3 {
        assert!((x[i] - target[i]).abs() < 1e-2, "coordinate {i}: {}", x[i]);
    }
    assert_eq!(o.steps(), 3000);
}

#[test]
fn clipping() {
    let mut g = vec![3.0f32, 4.0];
    assert_eq!(clip_grad_norm(&mut g, 1.0), 5.0);
    assert!((l2_norm(&g) - 1.0).abs() < 1e-6);
    let mut g = vec![0.3f32, 0.4];
    clip_grad_norm(&mut g, 1.0);
    assert_eq!(g, vec![0.3, 0.4]);
    let mut o = SgdConfig {
        lr: 1.0,
        momentum: 0.0,
        clip_norm: Some(1.0),
    }
    .build(2)
    .unwrap();
    let mut p = vec![0.0f32; 2];
    let info = o.step(&mut p, &[30.0, 40.0]).unwrap();
    assert!(info.clipped && info.grad_norm == 50.0);
    assert!((p[0] + 0.6).abs() < 1e-6 && (p[1] + 0.8).abs() < 1e-6);
}

#[test]
fn invalid_settings_and_inputs_are_errors() {
    for lr in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(AdamConfig {
            lr,
            ..AdamConfig::default()
        }
        .build(1)
        .is_err());
        assert!(SgdConfig {
            lr,
            momentum: 0.0,
            clip_norm: None
        }
        .build(1)
        .is_err());
    }
    assert!(AdamConfig {
        beta1: 1.0,
        ..AdamConfig::default()
    }
    .build(1)
    .is_err());
    assert!(AdamConfig {
        beta2: -0.1,
        ..AdamConfig::default()
    }
    .build(1)
    .is_err());
    assert!(AdamConfig {
        eps: 0.0,
        ..AdamConfig::default()
    }
    .build(1)
    .is_err());
    assert!(AdamConfig {
        clip_norm: Some(0.0),
        ..AdamConfig::default()
    }
    .build(1)
    .is_err());
    assert!(SgdConfig {
        lr: 0.1,
        momentum: 1.0,
        clip_norm: None
    }
    .build(1)
    .is_err());
    let mut o = AdamConfig::default().build(2).unwrap();
    let mut p = vec![0.0f32; 2];
    assert!(o.step(&mut p, &[1.0]).is_err());
    let e = o.step(&mut p, &[1.0, f32::NAN]).unwrap_err().to_string();
    assert!(e.contains("not finite"), "{e}");
    assert_eq!(
        p,
        vec![0.0, 0.0],
        "a rejected step leaves the parameters alone"
    );
}
