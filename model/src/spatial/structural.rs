//! A structural stiffness map: a line of spans, each with its own length, support and mid-span
//! stiffness and droppers, evaluated in closed form.
//!
//! # The parametric form
//!
//! Span j starts at the support at s_j and has length L_j; with x = s − s_j ∈ [0, L_j] and
//! ξ = x / L_j:
//!
//! ```text
//! k(x) = k_mid + (k_sup(ξ) − k_mid) · w(ξ) + Σ_d A · b((x − p_d) / (W/2))
//!   w(ξ)     = (1 + cos 2πξ) / 2                    support-to-mid-span softening: 1 at both
//!                                                   supports, 0 at mid-span
//!   k_sup(ξ) = k_a + (k_b − k_a) · (1 − cos πξ) / 2  the support stiffness, blended from the
//!                                                   span's own support k_a to the next one's k_b
//!   b(r)     = (1 + cos πr) / 2 for |r| < 1, else 0  raised-cosine dropper bump, full width W
//! ```
//!
//! k_a is the span's `k_support`, k_b the next span's (the last span ends at the first span's
//! support: the line repeats with period ΣL_j, before s = 0 as after the end). Every term has
//! zero slope where it joins the next (w' = 0 and k_sup' = 0 at the supports, b = b' = 0 at the
//! bump's ends), so k is C¹ along the whole line and across the repetition. With A ≥ 0, k is at
//! least min(k_mid, k_a, k_b) > 0.
//!
//! With k_a = k_b = K0(1 + v), k_mid = K0(1 − v) and no droppers a span is exactly one cosine,
//! K0(1 + v cos 2πξ): the paper's two-stiffness catenary.
//!
//! # TOML
//!
//! ```toml
//! [[span]]
//! length = 60.0          # m
//! k_support = 5400.0     # N/m at the support where this span starts
//! k_mid = 1900.0         # N/m at mid-span (of the softening term)
//! dropper_peak = 250.0   # N/m added at each dropper (>= 0)
//! dropper_width = 1.5    # m, full width of each bump
//! droppers = [4.5, 10.9, 17.3]   # m from this span's start; or `dropper_count = 9`: evenly
//!                                # spaced at L·i/(n + 1), i = 1..n
//! ```
//!
//! `dropper_peak` and `dropper_width` may be left out of a span without droppers. Unknown keys
//! are errors; every bump must lie inside its span: W/2 ≤ p_d ≤ L − W/2, positions increasing;
//! L/1000 ≤ W ≤ L and at most 1000 droppers a span; the spans' total length must be finite.

use std::f64::consts::PI;
use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use super::error::{MapError, SpecError};

/// Upper limit of `dropper_count` and of a `droppers` list, against typos (real spans have under
/// 20); it also bounds the work of the bounds search.
const MAX_DROPPERS_PER_SPAN: i64 = 1000;

/// Narrowest dropper bump, as a fraction of its span: real bumps are 1–2 m on 20–200 m spans, and
/// the bounds grid has 16·L/W points per span, so a vanishing width would ask for unbounded memory.
const MIN_DROPPER_WIDTH_FRACTION: f64 = 1e-3;

/// One span as the generator writes it and the file describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct SpanSpec {
    /// m
    pub length: f64,
    /// N/m at the support where the span starts.
    pub k_support: f64,
    /// N/m at mid-span, of the softening term.
    pub k_mid: f64,
    /// N/m added at each dropper.
    pub dropper_peak: f64,
    /// m, full width of each dropper bump.
    pub dropper_width: f64,
    /// m from the span's start, increasing.
    pub droppers: Vec<f64>,
}

/// A span ready to evaluate: the next support's stiffness resolved.
#[derive(Debug, Clone, PartialEq)]
struct Span {
    length: f64,
    k_start: f64,
    k_end: f64,
    k_mid: f64,
    peak: f64,
    half_width: f64,
    droppers: Vec<f64>,
}

impl Span {
    /// k at x ∈ [0, L] from the span's start.
    #[inline]
    fn stiffness(&self, x: f64) -> f64 {
        let xi = x / self.length;
        let (c2, c1) = ((2.0 * PI * xi).cos(), (PI * xi).cos());
        let softening = 0.5 * (1.0 + c2);
        // Written as convex combinations (weights >= 0 that sum to 1), so k >= min(k_mid, k_a,
        // k_b) holds in floating point too: `a + (b - a)·t` cancels to 0 when a >> b.
        let support = self.k_start * (0.5 * (1.0 + c1)) + self.k_end * (0.5 * (1.0 - c1));
        let mut k = self.k_mid * (0.5 * (1.0 - c2)) + support * softening;
        for &p in &self.droppers {
            let r = (x - p).abs() / self.half_width;
            if r < 1.0 {
                k += self.peak * 0.5 * (1.0 + (PI * r).cos());
            }
        }
        k
    }

    /// Evaluation points for the bounds: a uniform grid fine against both the softening and the
    /// bumps, plus the points where the form changes (mid-span, dropper centres, bump ends).
    fn grid(&self) -> Vec<f64> {
        let mut step = self.length / 256.0;
        if !self.droppers.is_empty() {
            step = step.min(self.half_width / 8.0);
        }
        let n = (self.length / step).ceil() as usize;
        let mut x: Vec<f64> = (0..=n).map(|i| self.length * i as f64 / n as f64).collect();
        x.push(0.5 * self.length);
        for &p in &self.droppers {
            x.extend([p - self.half_width, p, p + self.half_width]);
        }
        x.retain(|v| (0.0..=self.length).contains(v));
        x.sort_by(f64::total_cmp);
        x.dedup();
        x
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct StructuralMap {
    specs: Vec<SpanSpec>,
    spans: Vec<Span>,
    /// Support positions s_0 = 0, s_1, …, s_n = period.
    supports: Vec<f64>,
    bounds: (f64, f64),
}

impl StructuralMap {
    /// Checks the spans (keys in errors are TOML key paths) and builds the map.
    pub fn new(specs: &[SpanSpec]) -> Result<StructuralMap, SpecError> {
        if specs.is_empty() {
            return Err(SpecError {
                key: "span".into(),
                value: 0.0,
                allowed: "at least one [[span]]".into(),
            });
        }
        for (j, spec) in specs.iter().enumerate() {
            check_span(j, spec)?;
        }
        let mut supports = vec![0.0];
        let mut spans = Vec::with_capacity(specs.len());
        for (j, spec) in specs.iter().enumerate() {
            let next = &specs[(j + 1) % specs.len()];
            spans.push(Span {
                length: spec.length,
                k_start: spec.k_support,
                k_end: next.k_support,
                k_mid: spec.k_mid,
                peak: spec.dropper_peak,
                half_width: 0.5 * spec.dropper_width,
                droppers: spec.droppers.clone(),
            });
            supports.push(supports[j] + spec.length);
            // Past f64's range the line would repeat with an infinite period: k(s) NaN before 0.
            if !supports[j + 1].is_finite() {
                return Err(SpecError {
                    key: format!("span[{j}].length"),
                    value: spec.length,
                    allowed: "lengths whose sum, the line's length, is a finite number (m)".into(),
                });
            }
        }
        let mut map = StructuralMap {
            specs: specs.to_vec(),
            spans,
            supports,
            bounds: (0.0, 0.0),
        };
        map.bounds = map.bounds_of_pieces(&[(0.0, map.period())]);
        Ok(map)
    }

    /// Parses structural TOML; `path` names the file in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<StructuralMap, MapError> {
        let file: MapFile = toml::from_str(text).map_err(|e| parse_error(text, path, &e))?;
        let mut locations = Vec::new();
        let mut specs = Vec::with_capacity(file.span.len());
        for (j, entry) in file.span.into_iter().enumerate() {
            let table = entry.span();
            specs.push(
                entry
                    .into_inner()
                    .into_spec(j, table, text, path, &mut locations)?,
            );
        }
        StructuralMap::new(&specs).map_err(|e| {
            // A key of a list (`span[0].droppers`) is at the line of its first element.
            let element = format!("{}[", e.key);
            let line = locations
                .iter()
                .find(|(key, _)| *key == e.key || key.starts_with(&element))
                .map(|(_, offset)| line_of(text, *offset));
            MapError::TomlValue {
                path: path.to_path_buf(),
                line,
                key: e.key,
                value: e.value,
                allowed: e.allowed,
            }
        })
    }

    /// The spans as given.
    pub fn specs(&self) -> &[SpanSpec] {
        &self.specs
    }

    /// Support positions 0 = s_0 < s_1 < … < s_n = period, m.
    pub fn supports(&self) -> &[f64] {
        &self.supports
    }

    /// Length of the line, after which it repeats, m.
    pub fn period(&self) -> f64 {
        self.supports[self.supports.len() - 1]
    }

    /// Span index and position in it of s (wrapped into [0, period]).
    #[inline]
    fn locate(&self, s: f64) -> (usize, f64) {
        let period = self.period();
        let u = if (0.0..=period).contains(&s) {
            s
        } else {
            s.rem_euclid(period).clamp(0.0, period)
        };
        let j = self
            .supports
            .partition_point(|&x| x <= u)
            .saturating_sub(1)
            .min(self.spans.len() - 1);
        (j, u - self.supports[j])
    }

    /// k(s), N/m.
    #[inline]
    pub fn stiffness(&self, s: f64) -> f64 {
        let (j, x) = self.locate(s);
        self.spans[j].stiffness(x)
    }

    /// (min, max) of k over the line.
    pub fn bounds(&self) -> (f64, f64) {
        self.bounds
    }

    /// (min, max) of k for s in [a, b] (either order).
    pub fn bounds_over(&self, a: f64, b: f64) -> (f64, f64) {
        let period = self.period();
        match super::route_pieces(a, b, 0.0, period, |x| {
            x.rem_euclid(period).clamp(0.0, period)
        }) {
            None => self.bounds,
            Some(pieces) => self.bounds_of_pieces(&pieces),
        }
    }

    /// Bounds over pieces [a, b] ⊂ [0, period]: every span's grid in the piece and the piece's
    /// ends, then each local extremum of the grid refined by golden-section search between its
    /// neighbours (k is smooth there), so the bounds are the attained extremes to round-off.
    fn bounds_of_pieces(&self, pieces: &[(f64, f64)]) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(a, b) in pieces {
            for (j, span) in self.spans.iter().enumerate() {
                let (s0, s1) = (self.supports[j], self.supports[j + 1]);
                if s1 < a || s0 > b {
                    continue;
                }
                let (x0, x1) = ((a - s0).max(0.0), (b - s0).min(span.length));
                let mut x: Vec<f64> = span
                    .grid()
                    .into_iter()
                    .filter(|v| (x0..=x1).contains(v))
                    .collect();
                x.extend([x0, x1]);
                x.sort_by(f64::total_cmp);
                x.dedup();
                let (l, h) = refined_extremes(|v| span.stiffness(v), &x);
                lo = lo.min(l);
                hi = hi.max(h);
            }
        }
        (lo, hi)
    }
}

fn check_span(j: usize, spec: &SpanSpec) -> Result<(), SpecError> {
    let err = |field: &str, value: f64, allowed: String| SpecError {
        key: format!("span[{j}].{field}"),
        value,
        allowed,
    };
    let positive = |field: &str, value: f64, unit: &str| {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(err(field, value, format!("a finite number > 0 ({unit})")))
        }
    };
    positive("length", spec.length, "m")?;
    positive("k_support", spec.k_support, "N/m")?;
    positive("k_mid", spec.k_mid, "N/m")?;
    if !(spec.dropper_peak.is_finite() && spec.dropper_peak >= 0.0) {
        return Err(err(
            "dropper_peak",
            spec.dropper_peak,
            "a finite number >= 0 (N/m)".into(),
        ));
    }
    if spec.droppers.is_empty() {
        return Ok(());
    }
    if spec.droppers.len() > MAX_DROPPERS_PER_SPAN as usize {
        return Err(err(
            "droppers",
            spec.droppers.len() as f64,
            format!("at most {MAX_DROPPERS_PER_SPAN} droppers in a span"),
        ));
    }
    let (w, l) = (spec.dropper_width, spec.length);
    let narrowest = MIN_DROPPER_WIDTH_FRACTION * l;
    if !(w.is_finite() && w >= narrowest && w <= l) {
        return Err(err(
            "dropper_width",
            w,
            format!(
                "a finite number in [{narrowest}, {l}] (m, from {MIN_DROPPER_WIDTH_FRACTION} of the span length to all of it)"
            ),
        ));
    }
    let mut previous = f64::NEG_INFINITY;
    for (i, &p) in spec.droppers.iter().enumerate() {
        let (first, last) = (0.5 * w, l - 0.5 * w);
        if !(p.is_finite() && p >= first && p <= last && p > previous) {
            let order = if previous.is_finite() {
                format!(", greater than droppers[{}] = {previous}", i - 1)
            } else {
                String::new()
            };
            return Err(err(
                &format!("droppers[{i}]"),
                p,
                format!("in [{first}, {last}] m (the bump of width {w} m inside the span){order}"),
            ));
        }
        previous = p;
    }
    Ok(())
}

/// Min and max of f over sorted points x, each interior local extremum refined by golden-section
/// search on [x_i−1, x_i+1].
fn refined_extremes(f: impl Fn(f64) -> f64, x: &[f64]) -> (f64, f64) {
    let k: Vec<f64> = x.iter().map(|&v| f(v)).collect();
    let mut lo = k.iter().copied().fold(f64::INFINITY, f64::min);
    let mut hi = k.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    for i in 1..x.len().saturating_sub(1) {
        let (before, here, after) = (k[i - 1], k[i], k[i + 1]);
        if here > before && here >= after {
            hi = hi.max(golden_section(|v| -f(v), x[i - 1], x[i + 1]).map_or(hi, |m| -m));
        }
        if here < before && here <= after {
            lo = lo.min(golden_section(&f, x[i - 1], x[i + 1]).unwrap_or(lo));
        }
    }
    (lo, hi)
}

/// Minimum of a unimodal f on [a, b] by golden-section search.
fn golden_section(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> Option<f64> {
    const INVERSE_PHI: f64 = 0.618_033_988_749_894_8;
    let mut c = b - INVERSE_PHI * (b - a);
    let mut d = a + INVERSE_PHI * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..200 {
        if b - a <= 1e-12 * (1.0 + a.abs().max(b.abs())) {
            break;
        }
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - INVERSE_PHI * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + INVERSE_PHI * (b - a);
            fd = f(d);
        }
    }
    let best = fc.min(fd);
    best.is_finite().then_some(best)
}

/// The file as written: `[[span]]` tables with spans kept for error lines.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    span: Vec<Spanned<SpanEntry>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpanEntry {
    length: Spanned<f64>,
    k_support: Spanned<f64>,
    k_mid: Spanned<f64>,
    #[serde(default)]
    dropper_peak: Option<Spanned<f64>>,
    #[serde(default)]
    dropper_width: Option<Spanned<f64>>,
    #[serde(default)]
    droppers: Option<Vec<Spanned<f64>>>,
    #[serde(default)]
    dropper_count: Option<Spanned<i64>>,
}

impl SpanEntry {
    /// The spec of span j (`table` is the span table's byte range); records each key's byte
    /// offset in `locations` so later range errors can name the line.
    fn into_spec(
        self,
        j: usize,
        table: Range<usize>,
        text: &str,
        path: &Path,
        locations: &mut Vec<(String, usize)>,
    ) -> Result<SpanSpec, MapError> {
        let key = |field: &str| format!("span[{j}].{field}");
        let parse_error = |offset: usize, field: &str, message: String| MapError::TomlParse {
            path: path.to_path_buf(),
            line: Some(line_of(text, offset)),
            key: Some(key(field)),
            message,
        };
        let mut take = |field: &str, value: Spanned<f64>| {
            locations.push((key(field), value.span().start));
            value.into_inner()
        };
        let length = take("length", self.length);
        let k_support = take("k_support", self.k_support);
        let k_mid = take("k_mid", self.k_mid);
        let dropper_peak = self.dropper_peak.map(|v| take("dropper_peak", v));
        let dropper_width = self.dropper_width.map(|v| take("dropper_width", v));
        let droppers = match (self.droppers, self.dropper_count) {
            (Some(_), Some(count)) => {
                return Err(parse_error(
                    count.span().start,
                    "dropper_count",
                    "give either `droppers` or `dropper_count`, not both".into(),
                ))
            }
            (Some(list), None) => list
                .into_iter()
                .enumerate()
                .map(|(i, p)| take(&format!("droppers[{i}]"), p))
                .collect(),
            (None, Some(count)) => {
                let offset = count.span().start;
                let n = count.into_inner();
                let width = dropper_width.unwrap_or(0.0);
                // Evenly spaced bumps fit when the first, at L/(n + 1), is at least W/2 in.
                let fits = |n: i64| n == 0 || 0.5 * width * (n as f64 + 1.0) <= length;
                let geometry_valid = length.is_finite() && length > 0.0 && width > 0.0;
                if !(0..=MAX_DROPPERS_PER_SPAN).contains(&n) || (geometry_valid && !fits(n)) {
                    let max = if geometry_valid {
                        ((2.0 * length / width).floor() as i64 - 1).clamp(0, MAX_DROPPERS_PER_SPAN)
                    } else {
                        MAX_DROPPERS_PER_SPAN
                    };
                    return Err(MapError::TomlValue {
                        path: path.to_path_buf(),
                        line: Some(line_of(text, offset)),
                        key: key("dropper_count"),
                        value: n as f64,
                        allowed: format!(
                            "an integer in 0..={max} (bumps of width {width} m inside a {length} m span)"
                        ),
                    });
                }
                (1..=n)
                    .map(|i| length * i as f64 / (n as f64 + 1.0))
                    .collect()
            }
            (None, None) => Vec::new(),
        };
        let required = |value: Option<f64>, field: &str| match value {
            Some(v) => Ok(v),
            None if droppers.is_empty() => Ok(0.0),
            None => Err(parse_error(
                table.start,
                field,
                format!("missing field `{field}` (needed when the span has droppers)"),
            )),
        };
        Ok(SpanSpec {
            length,
            k_support,
            k_mid,
            dropper_peak: required(dropper_peak, "dropper_peak")?,
            dropper_width: required(dropper_width, "dropper_width")?,
            droppers,
        })
    }
}

/// Line (1-based) of a byte offset.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// A TOML/serde error with the line and the key path (`span[2].k_mid`) it is at.
fn parse_error(text: &str, path: &Path, err: &toml::de::Error) -> MapError {
    let message = err.message().trim().to_string();
    let (line, key) = match err.span() {
        Some(span) => (
            Some(line_of(text, span.start)),
            Some(key_at(text, span.start, &message)),
        ),
        None => (None, None),
    };
    MapError::TomlParse {
        path: path.to_path_buf(),
        line,
        key,
        message,
    }
}

/// Best-effort key path at a byte offset: `span[j]` from the `[[span]]` headers before it, plus
/// the key on that line or the key a missing/unknown-field message names.
fn key_at(text: &str, offset: usize, message: &str) -> String {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[offset..].find('\n').map_or(text.len(), |i| offset + i);
    let line = text[line_start..line_end].trim();
    let headers = text[..line_end]
        .lines()
        .filter(|l| l.trim_start().starts_with("[[span]]"))
        .count();
    let table = headers.checked_sub(1).map(|j| format!("span[{j}]"));
    let named = message
        .split('`')
        .nth(1)
        .filter(|_| message.starts_with("missing field") || message.starts_with("unknown field"));
    let leaf = match named {
        Some(name) => Some(name.to_string()),
        None if line.starts_with('[') || !line.contains('=') => None,
        None => line
            .split('=')
            .next()
            .map(|k| k.trim().trim_matches('"').to_string()),
    };
    match (table, leaf) {
        (Some(t), Some(l)) => format!("{t}.{l}"),
        (None, Some(l)) => l,
        (Some(t), None) => t,
        (None, None) => "span".to_string(),
    }
}
