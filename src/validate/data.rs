//! The published measurements of docs/validation/data/ (sources and tolerances in SOURCES.md),
//! embedded so `tidal validate` runs from the binary alone.

/// Martin & Moyce 1952, n^2 = 2, a = 2.25 in, Table 2: surge front, (T = t sqrt(2 g / a), Z = x / a).
pub const MM_FRONT: &str = include_str!("../../docs/validation/data/martin_moyce_1952_n2_2_front.csv");
/// The same column, Table 6: residual column, (tau = t sqrt(g / a), H = eta / (2 a)).
pub const MM_HEIGHT: &str = include_str!("../../docs/validation/data/martin_moyce_1952_n2_2_height.csv");
/// Martin & Moyce 1952, Figure 3 (digitised by PySPH): (a_m, T, Z) for both column sizes.
pub const MM_FIG3: &str = include_str!("../../docs/validation/data/martin_moyce_1952_n2_2_front_fig3.csv");

/// Rows of a CSV with a header line, every field a number.
pub fn rows(csv: &str) -> Vec<Vec<f64>> {
    csv.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').filter_map(|f| f.trim().parse::<f64>().ok()).collect())
        .collect()
}

/// Two columns of a CSV as (x, y) pairs.
pub fn pairs(csv: &str, x: usize, y: usize) -> Vec<(f64, f64)> {
    rows(csv).into_iter().filter(|r| r.len() > x.max(y)).map(|r| (r[x], r[y])).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn tables_parse_completely() {
        assert_eq!(super::pairs(super::MM_FRONT, 0, 1).len(), 15);
        assert_eq!(super::pairs(super::MM_HEIGHT, 0, 1).len(), 17);
        let fig3 = super::rows(super::MM_FIG3);
        assert_eq!(fig3.len(), 25);
        assert!(fig3.iter().all(|r| r.len() == 3));
    }
}
