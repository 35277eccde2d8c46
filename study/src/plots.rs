//! Line charts with ±1 standard-deviation bands, as SVG and PNG (plotters; the PNG text uses
//! the bundled DejaVu Sans, so no system fonts are needed).

use crate::error::StudyError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The font the PNG backend draws text with (DejaVu Sans, `assets/fonts/`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Makes the bundled font the `sans-serif` of every chart (text is measured with it even in
/// SVG). Idempotent.
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One curve: `(x, mean, std)` points and a legend label.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64, f64)>,
}

/// A chart's texts and axis range.
#[derive(Debug, Clone)]
pub struct Chart<'a> {
    /// Title.
    pub title: &'a str,
    /// X axis label.
    pub x_label: &'a str,
    /// Y axis label.
    pub y_label: &'a str,
    /// Y range; `None` fits the bands.
    pub y_range: Option<(f64, f64)>,
    /// Decimals of the x axis's labels (0 for episodes).
    pub x_decimals: usize,
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, chart: &Chart, series: &[Series]) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let x_max = series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).fold(1.0f64, f64::max);
    // A moving average has no value before its first full window: draw only where it has.
    let series: Vec<Series> =
        series.iter().map(|s| Series { label: s.label.clone(), points: s.points.iter().copied().filter(|p| p.1.is_finite()).collect() }).collect();
    let (y_lo, y_hi) = chart.y_range.unwrap_or_else(|| {
        let lo = series.iter().flat_map(|s| s.points.iter().map(|p| p.1 - p.2)).filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
        let hi = series.iter().flat_map(|s| s.points.iter().map(|p| p.1 + p.2)).filter(|v| v.is_finite()).fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() && hi.is_finite() && hi > lo { (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)) } else { (0.0, 1.0) }
    });
    let mut c = ChartBuilder::on(&root)
        .caption(chart.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..x_max, y_lo..y_hi)
        .map_err(e)?;
    // Episodes are whole numbers: no "50.0" on the axis.
    c.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .x_label_formatter(&|x| format!("{x:.*}", chart.x_decimals))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(e)?;
    for (i, s) in series.iter().enumerate().filter(|(_, s)| !s.points.is_empty()) {
        let colour = Palette99::pick(i).to_rgba();
        let band: Vec<(f64, f64)> = s
            .points
            .iter()
            .map(|&(x, m, d)| (x, (m + d).min(y_hi)))
            .chain(s.points.iter().rev().map(|&(x, m, d)| (x, (m - d).max(y_lo))))
            .filter(|p| p.1.is_finite())
            .collect();
        c.draw_series(std::iter::once(Polygon::new(band, colour.mix(0.15).filled()))).map_err(e)?;
        c.draw_series(LineSeries::new(s.points.iter().filter(|p| p.1.is_finite()).map(|&(x, m, _)| (x, m)), colour.stroke_width(2)))
            .map_err(e)?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    c.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font(("sans-serif", 13)).draw().map_err(e)?;
    root.present().map_err(e)
}

/// Writes `STEM.svg` and `STEM.png` (900 × 540).
pub fn write_chart(stem: &Path, chart: &Chart, series: &[Series]) -> Result<(), StudyError> {
    let io = |path: &Path, msg: String| StudyError::Io { path: path.to_owned(), source: std::io::Error::other(msg) };
    let (w, h) = (900u32, 540u32);
    register_font();
    let svg = stem.with_extension("svg");
    draw(SVGBackend::new(&svg, (w, h)).into_drawing_area(), chart, series).map_err(|m| io(&svg, m))?;
    let png = stem.with_extension("png");
    let mut buf = vec![0u8; (w * h * 3) as usize];
    draw(BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area(), chart, series).map_err(|m| io(&png, m))?;
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| io(&png, "bitmap size".into()))?;
    img.save(&png).map_err(|e| io(&png, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_is_written_as_svg_and_png() {
        let dir = std::env::temp_dir().join(format!("liftcell-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = Series { label: "lift".into(), points: (0..50).map(|i| (f64::from(i), f64::from(i) / 50.0, 0.1)).collect() };
        write_chart(&dir.join("x"), &Chart { title: "t", x_label: "episode", y_label: "success", y_range: Some((0.0, 1.0)), x_decimals: 0 }, &[s]).unwrap();
        let svg = std::fs::read_to_string(dir.join("x.svg")).unwrap();
        assert!(svg.contains("episode") && svg.contains("lift"));
        let png = image::open(dir.join("x.png")).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (900, 540));
        // Not blank: the curve and the text put dark pixels on the white.
        assert!(png.pixels().filter(|p| p.0[0] < 100).count() > 500);
    }
}
