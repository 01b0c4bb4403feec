//! The accuracy bench's plot: RMSE against render time on log-log axes, one series per volume,
//! each point labelled with its integrator, as SVG and PNG (plotters).
//!
//! plotters' bitmap backend draws text only through a font it is given (the workspace enables
//! its `ab_glyph` feature); the font is read at run time from `$PRZSWEEP_ACCURACY_FONT` or
//! `/usr/share/fonts` (DejaVu Sans first). If there is none (or the variable is `none`) both
//! plots are drawn without any text: axes, grid and points only.

use super::ladder::Measurement;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Plot size in pixels (SVG and PNG alike).
const PLOT_SIZE: (u32, u32) = (1000, 700);

/// One volume's points: per-rotation (time, RMSE) and the labelled summary per integrator.
struct Series {
    volume: String,
    /// (integrator, mean time over rotations, RMSE over all rotations' pixels).
    summary: Vec<(String, f64, f64)>,
    /// (time, RMSE) of each rotation.
    each: Vec<(f64, f64)>,
}

/// Short point labels: `trilinear-8` becomes `tri-8`.
fn short(name: &str) -> String {
    name.replace("trilinear-", "tri-")
}

fn series(rows: &[Measurement]) -> Vec<Series> {
    let mut out: Vec<Series> = Vec::new();
    for m in rows
        .iter()
        .filter(|m| !m.integrator.ends_with("(reference)"))
    {
        let idx = match out.iter().position(|s| s.volume == m.volume) {
            Some(i) => i,
            None => {
                out.push(Series {
                    volume: m.volume.clone(),
                    summary: Vec::new(),
                    each: Vec::new(),
                });
                out.len() - 1
            }
        };
        out[idx].each.push((m.time_ms, m.rmse));
        if !out[idx].summary.iter().any(|(n, _, _)| *n == m.integrator) {
            let same: Vec<&Measurement> = rows
                .iter()
                .filter(|o| o.volume == m.volume && o.integrator == m.integrator)
                .collect();
            let n = same.len() as f64;
            let time = same.iter().map(|o| o.time_ms).sum::<f64>() / n;
            // Every rotation's image has the same pixel count, so the RMSE over all of them
            // is the root of the mean of the squared per-image RMSEs.
            let rmse = (same.iter().map(|o| o.rmse * o.rmse).sum::<f64>() / n).sqrt();
            out[idx].summary.push((m.integrator.clone(), time, rmse));
        }
    }
    out
}

/// Finds a TrueType font: `$PRZSWEEP_ACCURACY_FONT`, DejaVu Sans, then any `.ttf` under
/// `/usr/share/fonts` (sorted, so the choice is repeatable).
fn font_file() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("PRZSWEEP_ACCURACY_FONT") {
        return (p != "none").then(|| PathBuf::from(p));
    }
    let dejavu = Path::new("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
    if dejavu.is_file() {
        return Some(dejavu.to_path_buf());
    }
    let mut found = Vec::new();
    let mut dirs = vec![PathBuf::from("/usr/share/fonts")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let p = entry.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ttf")) {
                found.push(p);
            }
        }
    }
    found.sort();
    found.into_iter().next()
}

/// Registers the font as plotters' `sans-serif`; returns its path, or None to draw no text.
fn register_font() -> Option<PathBuf> {
    let path = font_file()?;
    let bytes = std::fs::read(&path).ok()?;
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).ok()?;
    Some(path)
}

fn colour(n: usize) -> RGBColor {
    const COLOURS: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(23, 190, 207),
    ];
    COLOURS[n % COLOURS.len()]
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    data: &[Series],
    text: bool,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(e)?;
    // A zero error (e.g. `exact` on an axis-aligned view, where the trilinear field is linear
    // along every ray) has no place on a log axis: such points are left out.
    let points = || {
        data.iter()
            .flat_map(|s| s.each.iter().copied())
            .filter(|&(_, r)| r > 0.0)
    };
    let positive = |v: f64| v.max(1e-12);
    let (t0, t1) = points().fold((f64::INFINITY, 0.0f64), |(a, b), (t, _)| {
        (a.min(t), b.max(t))
    });
    let (r0, r1) = points().fold((f64::INFINITY, 0.0f64), |(a, b), (_, r)| {
        (a.min(positive(r)), b.max(positive(r)))
    });
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder
            .caption(
                "Accuracy ladder: error against render time",
                ("sans-serif", 24),
            )
            .x_label_area_size(45)
            .y_label_area_size(70);
    }
    let mut chart = builder
        .build_cartesian_2d(
            (t0 * 0.7..t1 * 1.6).log_scale(),
            (r0 * 0.5..r1 * 2.5).log_scale(),
        )
        .map_err(e)?;
    if text {
        chart
            .configure_mesh()
            .x_desc("render time (ms, median; mean over rotations)")
            .y_desc("RMSE vs reference (premultiplied RGBA)")
            .x_label_formatter(&|v| {
                if *v >= 10.0 {
                    format!("{v:.0}")
                } else {
                    format!("{v:.1}")
                }
            })
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
    } else {
        chart
            .configure_mesh()
            .disable_x_axis()
            .disable_y_axis()
            .draw()
            .map_err(e)?;
    }
    for (n, s) in data.iter().enumerate() {
        let c = colour(n);
        chart
            .draw_series(
                s.each
                    .iter()
                    .filter(|&&(_, r)| r > 0.0)
                    .map(|&(t, r)| Circle::new((t, positive(r)), 3, c.mix(0.35).stroke_width(1))),
            )
            .map_err(e)?;
        let line: Vec<(f64, f64)> = s
            .summary
            .iter()
            .map(|&(_, t, r)| (t, positive(r)))
            .collect();
        let drawn = chart
            .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
            .map_err(e)?;
        if text {
            drawn.label(s.volume.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 5, c.filled())))
            .map_err(e)?;
        if text {
            chart
                .draw_series(s.summary.iter().enumerate().map(|(k, (name, t, r))| {
                    // Offset in pixels from the point, so the label does not cover it;
                    // alternately above and below, so neighbours overlap less.
                    EmptyElement::at((*t, positive(*r)))
                        + Text::new(
                            short(name),
                            (7, if k % 2 == 0 { -18 } else { 4 }),
                            ("sans-serif", 13).into_font().color(&c),
                        )
                }))
                .map_err(e)?;
        }
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Draws the plot to `svg` and `png`; returns a note on how text was drawn.
pub fn plot(rows: &[Measurement], svg: &Path, png: &Path) -> Result<String, String> {
    let data = series(rows);
    let font = register_font();
    let text = font.is_some();
    draw(
        SVGBackend::new(svg, PLOT_SIZE).into_drawing_area(),
        &data,
        text,
    )
    .map_err(|m| format!("{}: {m}", svg.display()))?;
    draw(
        BitMapBackend::new(png, PLOT_SIZE).into_drawing_area(),
        &data,
        text,
    )
    .map_err(|m| format!("{}: {m}", png.display()))?;
    Ok(match font {
        Some(p) => format!("labels in font {}", p.display()),
        None => "no font found: plots drawn without text".to_string(),
    })
}
