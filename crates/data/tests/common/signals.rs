//! Test signals of `tools/audio_golden.py`, rebuilt bit-exactly: the same 64-bit LCG, the same
//! formulas, quantised to 16-bit integers (so one-ulp differences in sin/exp cannot matter),
//! and the same checksum so a test can prove it rebuilt the signal librosa saw.
#![allow(dead_code)]

use std::f64::consts::PI;

pub struct Lcg(u64);

impl Lcg {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub fn quantise(x: &[f64]) -> Vec<i64> {
    // numpy's round is half-to-even
    x.iter()
        .map(|v| (v * 32767.0).round_ties_even().clamp(-32768.0, 32767.0) as i64)
        .collect()
}

pub fn checksum(q: &[i64]) -> u64 {
    let p: u128 = (1 << 61) - 1;
    let mut total: u128 = 0;
    for (i, &v) in q.iter().enumerate() {
        total = (total + (i as u128 + 1) * (v + 40000) as u128) % p;
    }
    total as u64
}

pub fn to_f32(q: &[i64]) -> Vec<f32> {
    q.iter().map(|&v| (v as f64 / 32768.0) as f32).collect()
}

fn times(sr: u32, seconds: f64) -> Vec<f64> {
    (0..(f64::from(sr) * seconds) as usize)
        .map(|i| i as f64 / f64::from(sr))
        .collect()
}

pub fn click_track(sr: u32, seconds: f64, clicks: &[f64]) -> Vec<f64> {
    let t = times(sr, seconds);
    let mut x = vec![0.0; t.len()];
    for &t0 in clicks {
        for (xi, &ti) in x.iter_mut().zip(&t) {
            let d = ti - t0;
            if (0.0..0.05).contains(&d) {
                *xi += 0.8 * (-d / 0.01).exp() * (2.0 * PI * 1500.0 * d).sin();
            }
        }
    }
    x
}

pub fn speech_like(sr: u32, seconds: f64, seed: u64) -> Vec<f64> {
    let mut rng = Lcg::new(seed);
    let t = times(sr, seconds);
    let n = t.len();
    let noise: Vec<f64> = (0..n).map(|_| rng.uniform() - 0.5).collect();
    let mut x: Vec<f64> = noise.iter().map(|v| 0.002 * v).collect();
    let base_phase: Vec<f64> = t
        .iter()
        .map(|&ti| 2.0 * PI * (120.0 * ti - 30.0 / (2.0 * PI * 0.7) * (2.0 * PI * 0.7 * ti).cos()))
        .collect();
    let mut start = 0.15;
    loop {
        let dur = 0.12 + 0.18 * rng.uniform();
        let gap = 0.03 + 0.17 * rng.uniform();
        let f1 = 300.0 + 600.0 * rng.uniform();
        let f2 = 900.0 + 1600.0 * rng.uniform();
        let loud = 0.3 + 0.7 * rng.uniform();
        let fric = rng.uniform() < 0.4;
        if start + dur > seconds - 0.1 {
            break;
        }
        for i in 0..n {
            let d = t[i] - start;
            if (0.0..dur).contains(&d) {
                let env = (d / 0.02).min(1.0) * ((dur - d) / 0.06).min(1.0);
                let f0 = 120.0 + 30.0 * (2.0 * PI * 0.7 * t[i]).sin();
                let mut voice = 0.0;
                for h in 1..=20 {
                    let fh = f64::from(h) * f0;
                    let amp = (-((fh - f1) / 200.0).powi(2)).exp()
                        + 0.5 * (-((fh - f2) / 300.0).powi(2)).exp()
                        + 0.02;
                    voice += amp * (f64::from(h) * base_phase[i]).sin();
                }
                x[i] += 0.12 * loud * env * voice;
            }
            if fric && (-0.04..0.0).contains(&d) {
                x[i] += 0.15 * noise[i] * 2.0;
            }
        }
        start += dur + gap;
    }
    x
}

/// The named signals of one golden case, as f32 samples plus their checksums.
pub fn golden_signal(name: &str, sr: u32) -> (Vec<f32>, u64) {
    let x = match name {
        "clicks" => click_track(sr, 3.0, &[0.2, 0.55, 0.9, 1.3, 1.45, 2.0, 2.35, 2.7]),
        "speech" => speech_like(sr, 3.0, 12345),
        // tools/onset_golden.py: 20 s, the length of a synthetic test clip.
        "speech_20s_a" => speech_like(sr, 20.0, 4242),
        "speech_20s_b" => speech_like(sr, 20.0, 4243),
        other => panic!("unknown golden signal {other}"),
    };
    let q = quantise(&x);
    (to_f32(&q), checksum(&q))
}
