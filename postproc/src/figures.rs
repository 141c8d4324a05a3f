//! PNG figures (plotters) for docs/methods.md §5. Each function draws one figure
//! kind from plain data, so the CLI and the pipeline's report share them.
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::Path;

pub type FigResult = Result<(), Box<dyn std::error::Error>>;

/// Figure size in pixels.
pub const SIZE: (u32, u32) = (1000, 700);
const FONT: &str = "sans-serif";

/// Distinct colours for series and categories.
pub fn palette(k: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[k % C.len()]
}

/// One named line.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Draw markers at the points instead of a line.
    pub markers: bool,
}

/// One panel of stacked line plots sharing the x axis label.
pub struct Panel {
    pub y_label: String,
    pub series: Vec<Series>,
}

fn finite_range(v: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite() && (!log || *x > 0.0)) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        return (lo / 1.5, hi * 1.5);
    }
    if hi - lo < 1e-12 * (1.0 + hi.abs()) {
        let pad = 0.1 * (1.0 + hi.abs());
        return (lo - pad, hi + pad);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Stacked panels of lines over a common x (time series figures).
pub fn line_panels(path: &Path, title: &str, x_label: &str, panels: &[Panel]) -> FigResult {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 26))?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    let (x0, x1) = finite_range(panels.iter().flat_map(|p| p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0))), false);
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let (y0, y1) = finite_range(panel.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)), false);
        let mut chart = ChartBuilder::on(area).margin(12).x_label_area_size(40).y_label_area_size(80).build_cartesian_2d(x0..x1, y0..y1)?;
        chart.configure_mesh().x_desc(x_label).y_desc(panel.y_label.as_str()).label_style((FONT, 16)).draw()?;
        for (k, s) in panel.series.iter().enumerate() {
            let c = palette(k);
            let pts: Vec<(f64, f64)> = s.points.iter().cloned().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
            if s.markers {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?.label(s.name.as_str()).legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
            } else {
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
        }
        if !panel.series.is_empty() {
            chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font((FONT, 15)).position(SeriesLabelPosition::UpperRight).draw()?;
        }
    }
    root.present()?;
    Ok(())
}

/// A group of points with its legend entry.
pub struct PointGroup {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// 0 circle, 1 triangle, 2 cross, 3 square; 4–7 the same shapes
    /// hollow, larger, in the colour of the filled shape's group 0–3 (so a
    /// filled marker inside a hollow one of its shape means they agree).
    pub marker: usize,
}

/// A fitted curve y = k x^p drawn over the data.
pub struct Fit {
    pub label: String,
    pub p: f64,
    pub k: f64,
}

fn draw_points<'a, 'b: 'a, X, Y>(chart: &mut ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>, groups: &[PointGroup], fits: &[Fit], x_range: (f64, f64)) -> FigResult
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    for (k, g) in groups.iter().enumerate() {
        let pts: Vec<(f64, f64)> = g.points.iter().cloned().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        let m = g.marker;
        let name = g.name.as_str();
        if m >= 4 {
            let c = palette(m % 4);
            let st = c.stroke_width(2);
            match m % 4 {
                0 => {
                    chart.draw_series(pts.iter().map(|&p| Circle::new(p, 11, st)))?.label(name).legend(move |(x, y)| Circle::new((x + 10, y), 7, st));
                }
                1 => {
                    chart.draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 14, st)))?.label(name).legend(move |(x, y)| TriangleMarker::new((x + 10, y), 9, st));
                }
                2 => {
                    chart
                        .draw_series(pts.iter().map(|&p| EmptyElement::at(p) + Circle::new((0, 0), 11, st) + Cross::new((0, 0), 6, st)))?
                        .label(name)
                        .legend(move |(x, y)| Circle::new((x + 10, y), 7, st));
                }
                _ => {
                    chart
                        .draw_series(pts.iter().map(|&p| EmptyElement::at(p) + Rectangle::new([(-10, -10), (10, 10)], st)))?
                        .label(name)
                        .legend(move |(x, y)| Rectangle::new([(x + 3, y - 7), (x + 17, y + 7)], st));
                }
            }
            continue;
        }
        let c = palette(k);
        match m % 4 {
            0 => {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 6, c.filled())))?.label(name).legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
            }
            1 => {
                chart.draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 8, c.filled())))?.label(name).legend(move |(x, y)| TriangleMarker::new((x + 10, y), 7, c.filled()));
            }
            2 => {
                chart.draw_series(pts.iter().map(|&p| Cross::new(p, 6, c.stroke_width(3))))?.label(name).legend(move |(x, y)| Cross::new((x + 10, y), 5, c.stroke_width(3)));
            }
            _ => {
                chart
                    .draw_series(pts.iter().map(|&p| EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], c.filled())))?
                    .label(name)
                    .legend(move |(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], c.filled()));
            }
        }
    }
    for (k, f) in fits.iter().enumerate() {
        let c = palette(groups.len() + k).mix(0.9);
        let (a, b) = x_range;
        let n = 100;
        let pts: Vec<(f64, f64)> = (0..=n).map(|i| a * (b / a).powf(i as f64 / n as f64)).map(|x| (x, f.k * x.powf(f.p))).collect();
        chart.draw_series(LineSeries::new(pts, c.stroke_width(2)))?.label(f.label.as_str()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font((FONT, 15)).position(SeriesLabelPosition::UpperLeft).draw()?;
    Ok(())
}

/// Tick values for a log axis over `[lo, hi]` (`lo > 0`): 1, 2, 5 × 10^k,
/// or every integer multiple of the decade when that gives fewer than
/// three ticks.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi >= lo && hi.is_finite()) {
        return Vec::new();
    }
    let pick = |mults: &[f64]| -> Vec<f64> {
        let mut out = Vec::new();
        let mut k = lo.log10().floor() as i32;
        while 10f64.powi(k) <= hi {
            for &m in mults {
                // Decades as exact powers of ten, multiples from them.
                let v = m * 10f64.powi(k);
                if v >= lo && v <= hi {
                    out.push(v);
                }
            }
            k += 1;
        }
        out
    };
    let t = pick(&[1.0, 2.0, 5.0]);
    if t.len() >= 3 {
        t
    } else {
        pick(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    }
}

/// Scatter of point groups with optional power-law fits; log axes on request.
pub fn scatter(path: &Path, title: &str, x_label: &str, y_label: &str, groups: &[PointGroup], fits: &[Fit], log_x: bool, log_y: bool) -> FigResult {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let all = || groups.iter().flat_map(|g| g.points.iter().cloned());
    let (x0, x1) = finite_range(all().map(|p| p.0), log_x);
    let (y0, y1) = finite_range(all().map(|p| p.1).chain(fits.iter().flat_map(|f| [f.k * x0.powf(f.p), f.k * x1.powf(f.p)])), log_y);
    let mut b = ChartBuilder::on(&root);
    b.caption(title, (FONT, 26)).margin(15).x_label_area_size(50).y_label_area_size(80);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart.configure_mesh().x_desc(x_label).y_desc(y_label).label_style((FONT, 16)).draw()?;
            draw_points(&mut chart, groups, fits, (x0, x1))?;
        }};
    }
    // Log axes get their own 1-2-5 ticks: plotters' log key points put a
    // light tick a rounding step below each decade, so "10.0" was drawn twice.
    let (kx, ky) = (|| log_ticks(x0, x1), || log_ticks(y0, y1));
    match (log_x, log_y) {
        (true, true) => body!(b.build_cartesian_2d((x0..x1).log_scale().with_key_points(kx()), (y0..y1).log_scale().with_key_points(ky()))?),
        (true, false) => body!(b.build_cartesian_2d((x0..x1).log_scale().with_key_points(kx()), y0..y1)?),
        (false, true) => body!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(ky()))?),
        (false, false) => body!(b.build_cartesian_2d(x0..x1, y0..y1)?),
    }
    root.present()?;
    Ok(())
}

/// One collision class of a probability map.
pub struct MapCell {
    pub x: f64,
    pub y: f64,
    /// The probability drawn (0–1), e.g. P(merger).
    pub p: f64,
    /// Written beside the disc, e.g. "5/8".
    pub label: String,
}

/// Collision classes as discs coloured by a probability (viridis, with a
/// colour bar) on a log-x plane, each labelled, with `overlay` groups drawn
/// as hollow outlines around them (by [`PointGroup::marker`] modulo 4:
/// circle, triangle, square, in the colours of [`palette`]).
pub fn probability_map(path: &Path, title: &str, x_label: &str, y_label: &str, p_name: &str, cells: &[MapCell], overlay: &[PointGroup]) -> FigResult {
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let (main, bar) = root.split_horizontally(SIZE.0 - 170);
    // At least a decade of Ad, so that the 1-2-5 ticks have room.
    let (lo, hi) = finite_range(cells.iter().map(|c| c.x), true);
    let widen = (10.0 / (hi / lo)).max(1.0).sqrt();
    let (x0, x1) = (lo / widen, hi * widen);
    let (ylo, yhi) = finite_range(cells.iter().map(|c| c.y), false);
    // Room above and below for the discs, their labels and the legend.
    let pad = 0.35 * (yhi - ylo).max(0.2);
    let (y0, y1) = (ylo - pad, yhi + pad);
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (FONT, 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((x0..x1).log_scale().with_key_points(log_ticks(x0, x1)), y0..y1)?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).label_style((FONT, 16)).x_label_formatter(&|x| format!("{x}")).light_line_style(WHITE).draw()?;
    let color = |p: f64| ViridisRGB::get_color(p.clamp(0.0, 1.0) as f32);
    let shown = |x: f64, y: f64| x > 0.0 && x.is_finite() && y.is_finite();
    chart.draw_series(cells.iter().filter(|c| shown(c.x, c.y)).map(|c| {
        EmptyElement::at((c.x, c.y)) + Circle::new((0, 0), 10, color(c.p).filled()) + Text::new(c.label.clone(), (22, -8), (FONT, 16))
    }))?;
    for g in overlay {
        let pts: Vec<(f64, f64)> = g.points.iter().cloned().filter(|p| shown(p.0, p.1)).collect();
        let st = palette(g.marker % 4).stroke_width(3);
        let shape = move |m: usize, r: i32| -> Vec<(i32, i32)> {
            match m % 4 {
                1 => vec![(0, -r - 4), (r + 2, r - 2), (-r - 2, r - 2), (0, -r - 4)],
                _ => vec![(-r, -r), (r, -r), (r, r), (-r, r), (-r, -r)],
            }
        };
        let m = g.marker;
        if m % 4 == 0 {
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 15, st)))?.label(g.name.as_str()).legend(move |(x, y)| Circle::new((x + 10, y), 7, st));
        } else {
            chart
                .draw_series(pts.iter().map(|&p| EmptyElement::at(p) + PathElement::new(shape(m, 15), st)))?
                .label(g.name.as_str())
                .legend(move |(x, y)| PathElement::new(shape(m, 6).into_iter().map(|(a, b)| (x + 10 + a, y + b)).collect::<Vec<_>>(), st));
        }
    }
    if !overlay.is_empty() {
        chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font((FONT, 15)).position(SeriesLabelPosition::UpperLeft).draw()?;
    }
    colorbar(&bar, p_name, 0.0, 1.0, &|v| color(v))?;
    root.present()?;
    Ok(())
}

/// How particles are coloured in projected scatter plots.
pub enum Coloring<'a> {
    /// Categorical (origin): one colour per value, with a legend.
    Category(&'a [u32]),
    /// Continuous values with a colour bar (name, values).
    Value(&'a str, &'a [f64]),
}

fn value_color(v: f64, lo: f64, hi: f64) -> RGBColor {
    let t = if hi > lo { ((v - lo) / (hi - lo)).clamp(0.0, 1.0) } else { 0.5 };
    ViridisRGB::get_color(t as f32)
}

/// Diverging blue–white–red map for signed fields.
fn diverging(v: f64, lim: f64) -> RGBColor {
    let t = if lim > 0.0 { (v / lim).clamp(-1.0, 1.0) } else { 0.0 };
    let mix = |a: u8, b: u8, s: f64| (a as f64 + (b as f64 - a as f64) * s).round() as u8;
    if t < 0.0 {
        RGBColor(mix(255, 33, -t), mix(255, 102, -t), mix(255, 172, -t))
    } else {
        RGBColor(mix(255, 178, t), mix(255, 24, t), mix(255, 43, t))
    }
}

fn colorbar(area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>, name: &str, lo: f64, hi: f64, color: &dyn Fn(f64) -> RGBColor) -> FigResult {
    let (lo, hi) = if hi > lo { (lo, hi) } else { (lo - 0.5, lo + 0.5) };
    let mut chart = ChartBuilder::on(area).margin(15).x_label_area_size(30).y_label_area_size(70).caption(name, (FONT, 16)).build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart.configure_mesh().disable_x_mesh().disable_y_mesh().x_labels(0).label_style((FONT, 14)).draw()?;
    let n = 100;
    chart.draw_series((0..n).map(|i| {
        let a = lo + (hi - lo) * i as f64 / n as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, a), (1.0, b)], color(0.5 * (a + b)).filled())
    }))?;
    Ok(())
}

/// Three projected views (x–y, x–z, z–y) of a particle set.
pub fn particle_views(path: &Path, title: &str, pos: &[[f64; 3]], coloring: &Coloring) -> FigResult {
    let root = BitMapBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 24))?;
    let (views, bar) = root.split_horizontally(1330);
    let panes = views.split_evenly((1, 3));
    // One length scale for all views so the shape is not distorted.
    let c = crate::diag::centroid(pos);
    let half = pos.iter().flat_map(|p| (0..3).map(move |k| (p[k] - c[k]).abs())).fold(0.0f64, f64::max) * 1.08 + 1e-9;
    let (lo, hi) = match coloring {
        Coloring::Value(_, v) => finite_range(v.iter().cloned(), false),
        _ => (0.0, 1.0),
    };
    for (pane, (a, b, la, lb)) in panes.iter().zip([(0, 1, "x", "y"), (0, 2, "x", "z"), (2, 1, "z", "y")]) {
        let mut chart = ChartBuilder::on(pane)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((c[a] - half)..(c[a] + half), (c[b] - half)..(c[b] + half))?;
        chart.configure_mesh().x_desc(la).y_desc(lb).label_style((FONT, 14)).draw()?;
        // Draw far particles first (depth along the third axis).
        let depth = 3 - a - b;
        let mut order: Vec<usize> = (0..pos.len()).collect();
        order.sort_by(|&i, &j| pos[i][depth].total_cmp(&pos[j][depth]));
        match coloring {
            Coloring::Category(cat) => {
                let mut kinds: Vec<u32> = cat.to_vec();
                kinds.sort_unstable();
                kinds.dedup();
                chart.draw_series(order.iter().map(|&i| Circle::new((pos[i][a], pos[i][b]), 4, palette(cat[i] as usize).filled())))?;
                if a == 0 && b == 1 {
                    for k in kinds {
                        let col = palette(k as usize);
                        chart.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?.label(format!("origin {k}")).legend(move |(x, y)| Circle::new((x + 10, y), 5, col.filled()));
                    }
                    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font((FONT, 14)).draw()?;
                }
            }
            Coloring::Value(_, v) => {
                chart.draw_series(order.iter().map(|&i| Circle::new((pos[i][a], pos[i][b]), 4, value_color(v[i], lo, hi).filled())))?;
            }
        }
    }
    if let Coloring::Value(name, _) = coloring {
        colorbar(&bar, name, lo, hi, &|v| value_color(v, lo, hi))?;
    }
    root.present()?;
    Ok(())
}

/// A field on a uniform x–y plane.
pub struct Plane<'a> {
    pub nx: usize,
    pub ny: usize,
    pub x0: f64,
    pub y0: f64,
    pub hx: f64,
    pub hy: f64,
    /// Value at (ix, iy): `values[ix * ny + iy]`.
    pub values: &'a [f64],
}

/// Contour (filled colour map) of a plane with particle positions on top,
/// and beside it a profile with a reference line.
pub fn plane_and_profile(
    path: &Path,
    title: &str,
    plane: &Plane,
    field_name: &str,
    particles: &[(f64, f64)],
    profile: &[(f64, f64)],
    reference: &[(f64, f64)],
    profile_x_label: &str,
) -> FigResult {
    let root = BitMapBackend::new(path, (1500, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 24))?;
    let (left, right) = root.split_horizontally(1000);
    let (map, bar) = left.split_horizontally(860);
    let lim = plane.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (xa, xb) = (plane.x0, plane.x0 + plane.hx * (plane.nx - 1) as f64);
    let (ya, yb) = (plane.y0, plane.y0 + plane.hy * (plane.ny - 1) as f64);
    let mut chart = ChartBuilder::on(&map).margin(10).x_label_area_size(40).y_label_area_size(60).build_cartesian_2d(xa..xb, ya..yb)?;
    chart.configure_mesh().x_desc("x").y_desc("y").label_style((FONT, 14)).draw()?;
    chart.draw_series((0..plane.nx).flat_map(|ix| (0..plane.ny).map(move |iy| (ix, iy))).map(|(ix, iy)| {
        let x = plane.x0 + plane.hx * ix as f64;
        let y = plane.y0 + plane.hy * iy as f64;
        Rectangle::new([(x - 0.5 * plane.hx, y - 0.5 * plane.hy), (x + 0.5 * plane.hx, y + 0.5 * plane.hy)], diverging(plane.values[ix * plane.ny + iy], lim).filled())
    }))?;
    chart.draw_series(particles.iter().map(|&p| Circle::new(p, 2, BLACK.filled())))?;
    colorbar(&bar, field_name, -lim, lim, &|v| diverging(v, lim))?;
    let (px0, px1) = finite_range(profile.iter().chain(reference).map(|p| p.0), false);
    let (py0, py1) = finite_range(profile.iter().chain(reference).map(|p| p.1), false);
    let mut chart: ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>> =
        ChartBuilder::on(&right).margin(15).x_label_area_size(40).y_label_area_size(60).build_cartesian_2d(px0..px1, py0..py1)?;
    chart.configure_mesh().x_desc(profile_x_label).y_desc("y").label_style((FONT, 14)).draw()?;
    let (c0, c1) = (palette(0), palette(1));
    chart.draw_series(LineSeries::new(profile.to_vec(), c0.stroke_width(2)))?.label("through the agglomerate").legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c0.stroke_width(2)));
    chart.draw_series(LineSeries::new(reference.to_vec(), c1.stroke_width(1)))?.label("ambient u = S y").legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c1.stroke_width(1)));
    chart.configure_series_labels().background_style(WHITE.mix(0.85)).border_style(BLACK).label_font((FONT, 14)).position(SeriesLabelPosition::UpperLeft).draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn log_ticks_are_one_two_five_and_unique() {
        assert_eq!(super::log_ticks(0.9, 35.0), vec![1.0, 2.0, 5.0, 10.0, 20.0]);
        assert_eq!(super::log_ticks(3.5, 900.0), vec![5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0]);
        // Less than a decade: every multiple.
        assert_eq!(super::log_ticks(2.5, 7.5), vec![3.0, 4.0, 5.0, 6.0, 7.0]);
    }
}
