//! What the plots of `flight-report` and `plot-flight` share: one colour per airframe, axis ranges.

use plotters::style::RGBColor;

/// The colour of airframe `i` (matplotlib's ten "tab" colours, repeating).
pub fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// The range of an axis over the finite values of `it`, padded by 5 % (and never empty: a constant
/// series gets a small span around it, no values give `(-1, 1)`).
pub fn range(it: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = it
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12).max(hi.abs().max(lo.abs()) * 1e-9);
    (lo - pad, hi + pad)
}
