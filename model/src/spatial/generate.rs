//! `plant map generate`: random but reproducible structural maps, written as structural TOML or
//! sampled into a dense CSV.
//!
//! Reproducible: the only randomness is a ChaCha8 stream seeded from the u64 seed (a specified
//! algorithm, the same on every platform), mapped to [0, 1) by taking its top 53 bits (done here
//! rather than with `rand`'s range sampling, whose algorithm may change between versions), and
//! every written number is rounded first and printed with a fixed number of decimals, so a seed
//! gives the same bytes everywhere, and the map read back is the one generated.
//!
//! Per span: length uniform in `--span-length`; k_support in [5000, 5800] N/m and k_mid in
//! [1700, 2200] N/m (around the paper's K0(1 ± v) = 5400 / 1800 N/m); dropper peak in [150, 400]
//! N/m, width in [1, 2] m; the first and last dropper 4–5.5 m from the supports, the others evenly
//! between them, jittered by up to ±0.25 m.

use std::fmt::Write as _;
use std::path::Path;
use std::str::FromStr;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::dense::MAX_SAMPLE_SPACING;
use super::error::MapError;
use super::structural::{SpanSpec, StructuralMap};
use super::{MapFormat, SpatialMap};
use crate::catenary::Catenary;

const K_SUPPORT: (f64, f64) = (5000.0, 5800.0);
const K_MID: (f64, f64) = (1700.0, 2200.0);
const DROPPER_PEAK: (f64, f64) = (150.0, 400.0);
const DROPPER_WIDTH: (f64, f64) = (1.0, 2.0);
/// Distance of the first and last dropper from their support, m.
const END_DROPPER_OFFSET: (f64, f64) = (4.0, 5.5);
/// Largest shift of an interior dropper from even spacing, m.
const DROPPER_JITTER: f64 = 0.25;
const SPAN_LENGTH_LIMITS: (f64, f64) = (20.0, 200.0);
const MAX_SPANS: usize = 10_000;
/// Coarsest CSV sampling: half the reader's gap limit, so the closing sample is never a gap.
const MAX_CSV_STEP: f64 = 0.5 * MAX_SAMPLE_SPACING;
const MIN_CSV_STEP: f64 = 0.01;

/// `plant map generate` options.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerateOptions {
    pub spans: usize,
    pub span_length: LengthRange,
    pub droppers: usize,
    pub seed: u64,
    /// Sample spacing of a CSV output, m.
    pub csv_step: f64,
}

/// `55..65` (uniform in [55, 65] m) or `60` (every span 60 m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthRange {
    pub min: f64,
    pub max: f64,
}

impl FromStr for LengthRange {
    type Err = String;

    fn from_str(text: &str) -> Result<LengthRange, String> {
        let number = |t: &str| {
            t.trim()
                .parse::<f64>()
                .map_err(|e| format!("{t:?} is not a length in m: {e}"))
        };
        let (min, max) = match text.split_once("..") {
            Some((a, b)) => (number(a)?, number(b)?),
            None => {
                let v = number(text)?;
                (v, v)
            }
        };
        Ok(LengthRange { min, max })
    }
}

impl std::fmt::Display for LengthRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.min == self.max {
            write!(f, "{}", self.min)
        } else {
            write!(f, "{}..{}", self.min, self.max)
        }
    }
}

impl GenerateOptions {
    fn check(&self) -> Result<(), MapError> {
        let bad = |option: &'static str, value: String, allowed: String| {
            Err(MapError::GenerateOption {
                option,
                value,
                allowed,
            })
        };
        if !(1..=MAX_SPANS).contains(&self.spans) {
            return bad(
                "spans",
                self.spans.to_string(),
                format!("allowed is 1..={MAX_SPANS}"),
            );
        }
        let LengthRange { min, max } = self.span_length;
        let (lo, hi) = SPAN_LENGTH_LIMITS;
        if !(min.is_finite() && max.is_finite() && lo <= min && min <= max && max <= hi) {
            return bad(
                "span-length",
                self.span_length.to_string(),
                format!("allowed is MIN..MAX with {lo} <= MIN <= MAX <= {hi} (m)"),
            );
        }
        // Interior droppers must stay apart by more than a bump width after their jitter.
        let room = min - 2.0 * END_DROPPER_OFFSET.1;
        let max_droppers = (room / (DROPPER_WIDTH.1 + 2.0 * DROPPER_JITTER)).floor() as usize + 1;
        if self.droppers > max_droppers {
            return bad(
                "droppers",
                self.droppers.to_string(),
                format!("allowed is 0..={max_droppers} for spans of at least {min} m"),
            );
        }
        if !(MIN_CSV_STEP..=MAX_CSV_STEP).contains(&self.csv_step) {
            return bad(
                "step",
                self.csv_step.to_string(),
                format!("allowed is {MIN_CSV_STEP}..={MAX_CSV_STEP} (m)"),
            );
        }
        Ok(())
    }

    /// The command that generates this map (without the output file).
    pub fn command_line(&self) -> String {
        format!(
            "plant map generate --spans {} --span-length {} --droppers {} --seed {}",
            self.spans, self.span_length, self.droppers, self.seed
        )
    }
}

/// Uniform samples in [lo, hi) from the top 53 bits of the ChaCha8 stream.
struct Draw(ChaCha8Rng);

impl Draw {
    fn uniform(&mut self, (lo, hi): (f64, f64)) -> f64 {
        let unit = (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }
}

/// Rounded to `decimals` decimals: the double nearest the decimal, as its text parses back.
fn rounded(x: f64, decimals: i32) -> f64 {
    let scale = 10f64.powi(decimals);
    (x * scale).round() / scale
}

/// The spans of a generated map.
pub fn generate_spans(options: &GenerateOptions) -> Result<Vec<SpanSpec>, MapError> {
    options.check()?;
    let mut draw = Draw(ChaCha8Rng::seed_from_u64(options.seed));
    let n = options.droppers;
    let range = (options.span_length.min, options.span_length.max);
    let specs: Vec<SpanSpec> = (0..options.spans)
        .map(|_| {
            let length = rounded(draw.uniform(range), 2);
            let k_support = rounded(draw.uniform(K_SUPPORT), 0);
            let k_mid = rounded(draw.uniform(K_MID), 0);
            let dropper_peak = rounded(draw.uniform(DROPPER_PEAK), 0);
            let dropper_width = rounded(draw.uniform(DROPPER_WIDTH), 2);
            let droppers = match n {
                0 => Vec::new(),
                1 => {
                    let jitter = (-DROPPER_JITTER, DROPPER_JITTER);
                    vec![rounded(0.5 * length + draw.uniform(jitter), 2)]
                }
                _ => {
                    let first = draw.uniform(END_DROPPER_OFFSET);
                    let last = length - draw.uniform(END_DROPPER_OFFSET);
                    (0..n)
                        .map(|i| {
                            let even = first + (last - first) * i as f64 / (n - 1) as f64;
                            let jitter = if i == 0 || i == n - 1 {
                                0.0
                            } else {
                                draw.uniform((-DROPPER_JITTER, DROPPER_JITTER))
                            };
                            rounded(even + jitter, 2)
                        })
                        .collect()
                }
            };
            SpanSpec {
                length,
                k_support,
                k_mid,
                dropper_peak,
                dropper_width,
                droppers,
            }
        })
        .collect();
    Ok(specs)
}

/// A generated map, checked.
pub fn generate_map(options: &GenerateOptions) -> Result<StructuralMap, MapError> {
    let specs = generate_spans(options)?;
    // The option checks keep every bump inside its span; a failure here would be a bug in them.
    StructuralMap::new(&specs).map_err(|e| MapError::GenerateOption {
        option: "span-length",
        value: options.span_length.to_string(),
        allowed: format!("the spans it gives must be valid: {e}"),
    })
}

/// Structural TOML of a map, with a header comment saying what it is and how it was made.
pub fn structural_toml(map: &StructuralMap, made_by: &str) -> String {
    let (lo, hi) = map.bounds();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Catenary stiffness map, structural form (plant::spatial::structural): {} spans, {:.2} m,",
        map.specs().len(),
        map.period()
    );
    let _ = writeln!(
        s,
        "# k from {lo:.1} to {hi:.1} N/m; the line repeats after its last span."
    );
    let _ = writeln!(s, "# Written by `{made_by}`.");
    for spec in map.specs() {
        let _ = writeln!(s, "\n[[span]]");
        let _ = writeln!(s, "length = {:.2}", spec.length);
        let _ = writeln!(s, "k_support = {:.1}", spec.k_support);
        let _ = writeln!(s, "k_mid = {:.1}", spec.k_mid);
        if !spec.droppers.is_empty() {
            let _ = writeln!(s, "dropper_peak = {:.1}", spec.dropper_peak);
            let _ = writeln!(s, "dropper_width = {:.2}", spec.dropper_width);
            let list: Vec<String> = spec.droppers.iter().map(|p| format!("{p:.2}")).collect();
            let _ = writeln!(s, "droppers = [{}]", list.join(", "));
        }
    }
    s
}

/// The map sampled every `step` m over one period as CSV `s,k` (s to the mm, k to the mN/m),
/// closing with a sample at start + period whose k is the first one, as the reader requires.
pub fn dense_csv(map: &SpatialMap, step: f64) -> String {
    // s in whole mm, so that its 3-decimal text parses back to the s that k was evaluated at.
    let to_mm = |s: f64| (s * 1000.0).round() / 1000.0;
    let (start, period) = (map.start(), map.period());
    let end = to_mm(start + period);
    let mut out = String::from("s,k\n");
    let first_k = format!("{:.3}", map.stiffness(to_mm(start)));
    let mut i = 0u64;
    loop {
        let s = to_mm(start + i as f64 * step);
        if s > end - 0.5e-3 {
            break;
        }
        let k = if i == 0 {
            first_k.clone()
        } else {
            format!("{:.3}", map.stiffness(s))
        };
        let _ = writeln!(out, "{s:.3},{k}");
        i += 1;
    }
    let _ = writeln!(out, "{end:.3},{first_k}");
    out
}

/// `plant map generate … OUT`: structural TOML if OUT ends in .toml, dense CSV if .csv.
pub fn generate_file(options: &GenerateOptions, out: &Path) -> Result<(), MapError> {
    let format = MapFormat::of(out)?;
    let map = generate_map(options)?;
    let text = match format {
        MapFormat::Toml => structural_toml(&map, &options.command_line()),
        MapFormat::Csv => dense_csv(&SpatialMap::Structural(map), options.csv_step),
    };
    std::fs::write(out, text).map_err(|cause| MapError::Write {
        path: out.to_path_buf(),
        cause,
    })
}
