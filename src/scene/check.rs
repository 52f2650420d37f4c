//! Helpers for the per-section `validate` functions: a field-named failure (`Invalid`), range
//! checks that word their message the same way everywhere, and number formatting that shows a
//! value as written (`1e-39`, not 39 zeros).

/// A failed check: the dotted field and what is wrong with it (the scene adds the origin).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Invalid {
    pub field: String,
    pub msg: String,
}

pub(crate) type Checked = std::result::Result<(), Invalid>;

pub(crate) fn invalid(field: impl Into<String>, msg: impl Into<String>) -> Invalid {
    Invalid { field: field.into(), msg: msg.into() }
}

/// Non-finite values as TOML writes them.
fn non_finite(v: f64) -> Option<String> {
    if v.is_nan() {
        Some("nan".into())
    } else if v.is_infinite() {
        Some(if v > 0.0 { "inf" } else { "-inf" }.into())
    } else {
        None
    }
}

/// An f64 as its shortest decimal, in exponent form when very large or small.
pub(crate) fn fmt_f64(v: f64) -> String {
    if let Some(s) = non_finite(v) {
        return s;
    }
    if v == 0.0 || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// An f32 as its shortest decimal (the value the scene holds, as it was written).
pub(crate) fn fmt_f32(v: f32) -> String {
    if let Some(s) = non_finite(f64::from(v)) {
        return s;
    }
    if v == 0.0 || (1e-4..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A derived quantity to 4 significant digits: `7315`, `0.0195`, `6.536e-4`.
pub(crate) fn fmt_approx(v: f64) -> String {
    if let Some(s) = non_finite(v) {
        return s;
    }
    let a = v.abs();
    if v == 0.0 {
        "0".into()
    } else if (1e-3..1e6).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{v:.3e}");
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.')),
            _ => s,
        }
    }
}

pub(crate) fn fmt3(v: [f32; 3]) -> String {
    format!("[{}, {}, {}]", fmt_f32(v[0]), fmt_f32(v[1]), fmt_f32(v[2]))
}

/// A count with thousands separators: `1,048,576`.
pub fn fmt_count(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A magnitude that may exceed every integer type: exact below 1e15, else `about 1.2e22`.
pub(crate) fn fmt_magnitude(v: f64) -> String {
    if v < 1e15 {
        fmt_count(v.round() as u64)
    } else {
        format!("about {v:.1e}")
    }
}

pub(crate) const AXES: [&str; 3] = ["x", "y", "z"];

/// Checks of the keys of one table, named `<prefix>.<key>`.
pub(crate) struct Section<'a> {
    pub prefix: &'a str,
}

impl Section<'_> {
    pub fn field(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.prefix)
        }
    }

    pub fn err(&self, key: &str, msg: impl Into<String>) -> Invalid {
        invalid(self.field(key), msg)
    }

    pub fn finite(&self, key: &str, v: f32) -> Checked {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.err(key, format!("must be a finite number, got {v}")))
        }
    }

    pub fn vec3(&self, key: &str, v: [f32; 3]) -> Checked {
        if v.iter().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err(self.err(key, format!("must be finite numbers, got {}", fmt3(v))))
        }
    }

    /// Finite, with length at least 1e-6 (a direction; `example` names one in the error).
    pub fn direction(&self, key: &str, v: [f32; 3], example: &str) -> Checked {
        self.vec3(key, v)?;
        let n = norm(v.map(f64::from));
        if n >= 1e-6 {
            Ok(())
        } else {
            Err(self.err(key, format!("{} has length {}; give a direction such as {example}", fmt3(v), fmt_approx(n))))
        }
    }

    pub fn positive(&self, key: &str, v: f32) -> Checked {
        self.finite(key, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.err(key, format!("must be > 0, got {}", fmt_f32(v))))
        }
    }

    pub fn non_negative(&self, key: &str, v: f32) -> Checked {
        self.finite(key, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.err(key, format!("must be >= 0, got {}", fmt_f32(v))))
        }
    }

    /// `lo < v <= hi` if `open_lo`, else `lo <= v <= hi`.
    pub fn range(&self, key: &str, v: f32, lo: f32, hi: f32, open_lo: bool) -> Checked {
        self.finite(key, v)?;
        let ok = if open_lo { v > lo && v <= hi } else { v >= lo && v <= hi };
        if ok {
            Ok(())
        } else {
            let allowed = if open_lo { format!("{lo} < value <= {hi}") } else { format!("{lo}..={hi}") };
            Err(self.err(key, format!("{} is out of range; allowed: {allowed}", fmt_f32(v))))
        }
    }

    /// Every component in `lo..=hi`.
    pub fn vec3_range(&self, key: &str, v: [f32; 3], lo: f32, hi: f32, what: &str) -> Checked {
        self.vec3(key, v)?;
        if v.iter().all(|x| (lo..=hi).contains(x)) {
            Ok(())
        } else {
            Err(self.err(key, format!("{} is out of range; each component must be in {lo}..={hi} ({what})", fmt3(v))))
        }
    }

    pub fn int_range(&self, key: &str, v: u32, lo: u32, hi: u32, unit: &str) -> Checked {
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
            Err(self.err(key, format!("{v} is out of range; allowed: {lo}..={hi}{unit}")))
        }
    }
}

/// Length of a 3-vector in f64 (no overflow or underflow for f32 inputs).
pub(crate) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}
