//! Piecewise-linear tables (pump curves, CSV-driven profiles).

/// Linear interpolation of `ys` over strictly increasing `xs`, held constant outside the range.
///
/// An empty table gives 0; a single point gives its value everywhere.
pub fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len().min(ys.len());
    if n == 0 {
        return 0.0;
    }
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    // binary search for the segment [xs[i], xs[i+1]] holding x
    let i = match xs[..n].binary_search_by(|v| v.total_cmp(&x)) {
        Ok(i) => return ys[i],
        Err(i) => i - 1,
    };
    let w = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + w * (ys[i + 1] - ys[i])
}

#[cfg(test)]
mod tests {
    use super::interp;

    #[test]
    fn interpolates_and_holds() {
        let xs = [0.0, 1.0, 3.0];
        let ys = [10.0, 20.0, 0.0];
        assert_eq!(interp(&xs, &ys, -1.0), 10.0);
        assert_eq!(interp(&xs, &ys, 0.5), 15.0);
        assert_eq!(interp(&xs, &ys, 1.0), 20.0);
        assert_eq!(interp(&xs, &ys, 2.0), 10.0);
        assert_eq!(interp(&xs, &ys, 9.0), 0.0);
        assert_eq!(interp(&[], &[], 1.0), 0.0);
    }
}
