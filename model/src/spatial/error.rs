//! Errors of reading, checking, generating and plotting stiffness maps. Every variant names the
//! file and, where the input has one, the line (CSV, TOML) and the key (TOML), so the one-line
//! message points at what to fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum MapError {
    // `cause` rather than `source`: the message already carries it, and a source chain would
    // print it twice in `{:#}`.
    #[error("{}: cannot read map: {cause}", path.display())]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}: cannot write: {cause}", path.display())]
    Write {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}: a map file must end in .csv (dense `s,k`) or .toml (structural)", path.display())]
    UnknownFormat { path: PathBuf },

    #[error("{}:1: header must be `s,k`, found {found:?}", path.display())]
    CsvHeader { path: PathBuf, found: String },
    /// A row that is not two numbers (including a missing value, `12.5,`).
    #[error("{}:{line}: {message}", path.display())]
    CsvRow {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A value outside its allowed range: NaN, ±inf, k ≤ 0.
    #[error("{}:{line}: {column} = {value}: allowed is {allowed}", path.display())]
    CsvValue {
        path: PathBuf,
        line: usize,
        column: &'static str,
        value: f64,
        allowed: String,
    },
    /// s not strictly increasing (unsorted or repeated).
    #[error("{}:{line}: s = {s} must be greater than the previous sample's s = {previous}", path.display())]
    CsvOrder {
        path: PathBuf,
        line: usize,
        s: f64,
        previous: f64,
    },
    /// Consecutive samples further apart than the densest feature allows: taken as missing rows.
    #[error("{}:{line}: gap: s = {s} is {} m after the previous sample (s = {previous}); allowed is at most {max_spacing} m", path.display(), s - previous)]
    CsvGap {
        path: PathBuf,
        line: usize,
        s: f64,
        previous: f64,
        max_spacing: f64,
    },
    #[error("{}: {found} sample(s); a map needs at least {min}", path.display())]
    TooFewSamples {
        path: PathBuf,
        found: usize,
        min: usize,
    },
    /// The map repeats beyond its last sample, so the last k must equal the first.
    #[error("{}:{line}: last k = {k_last} must equal the first k = {k_first} (the map repeats with period s_last - s_first)", path.display())]
    NotPeriodic {
        path: PathBuf,
        line: usize,
        k_first: f64,
        k_last: f64,
    },

    /// TOML syntax, a wrong type, a missing key or an unknown key.
    #[error("{}{}: {}{message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default(),
        key.as_ref().map(|k| format!("key `{k}`: ")).unwrap_or_default())]
    TomlParse {
        path: PathBuf,
        line: Option<usize>,
        key: Option<String>,
        message: String,
    },
    /// A structural parameter outside its allowed range.
    #[error("{}{}: key `{key}` = {value}: allowed is {allowed}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    TomlValue {
        path: PathBuf,
        line: Option<usize>,
        key: String,
        value: f64,
        allowed: String,
    },

    /// `plant map generate` options that cannot make a valid map.
    #[error("--{option} {value}: {allowed}")]
    GenerateOption {
        option: &'static str,
        value: String,
        allowed: String,
    },
    #[error("{}: cannot plot: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}

/// A structural parameter outside its range, before it is tied to a file: `key` is the TOML key
/// path (`span[3].k_mid`, `span[0].droppers[2]`).
#[derive(Debug, Clone, PartialEq)]
pub struct SpecError {
    pub key: String,
    pub value: f64,
    pub allowed: String,
}

impl std::fmt::Display for SpecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`{}` = {}: allowed is {}",
            self.key, self.value, self.allowed
        )
    }
}

impl std::error::Error for SpecError {}
