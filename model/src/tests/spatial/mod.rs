//! Tests of the spatial catenary: dense and structural maps, their errors, the generator, and the
//! cross-check against the paper's two-stiffness catenary.

use super::*;

mod cross_check;
mod dense_map;
mod fuzz;
mod generator;
mod structural_map;

use std::path::Path;

/// A dense map parsed from CSV text, panicking on errors (tests only).
fn dense(text: &str) -> DenseMap {
    DenseMap::from_csv_str(text, Path::new("map.csv")).unwrap()
}

fn csv_error(text: &str) -> MapError {
    DenseMap::from_csv_str(text, Path::new("map.csv")).unwrap_err()
}

fn structural(text: &str) -> StructuralMap {
    StructuralMap::from_toml_str(text, Path::new("map.toml")).unwrap()
}

fn toml_error(text: &str) -> MapError {
    StructuralMap::from_toml_str(text, Path::new("map.toml")).unwrap_err()
}

/// n spans of length l, each exactly one cosine K0(1 + v cos 2πξ), without droppers.
fn cosine_spans(n: usize, l: f64, k0: f64, v: f64) -> Vec<SpanSpec> {
    vec![
        SpanSpec {
            length: l,
            k_support: k0 * (1.0 + v),
            k_mid: k0 * (1.0 - v),
            dropper_peak: 0.0,
            dropper_width: 0.0,
            droppers: Vec::new(),
        };
        n
    ]
}

/// Largest |left − right| one-sided difference quotient at x, the test of C¹ at a point.
fn slope_jump(f: impl Fn(f64) -> f64, x: f64, eps: f64) -> f64 {
    let right = (f(x + eps) - f(x)) / eps;
    let left = (f(x) - f(x - eps)) / eps;
    (right - left).abs()
}
