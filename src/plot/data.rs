//! The finite data of a figure: every series' finite points and each panel's y extent, checked
//! (no empty figure or panel) before anything is planned.

use super::{Figure, Panel, PlotError, Series, Style};

/// Finite data of one series, ready to draw.
pub(super) struct SeriesData {
    /// Legend label (empty: not listed).
    pub(super) label: String,
    /// Colour and line style.
    pub(super) style: Style,
    /// Times of the finite points.
    pub(super) t: Vec<f64>,
    /// Values of the finite points.
    pub(super) y: Vec<f64>,
}

/// Finite data of one panel and its raw y extent.
pub(super) struct PanelData {
    /// The panel's series, in the panel's order.
    pub(super) series: Vec<SeriesData>,
    /// Smallest finite y, reference line included.
    pub(super) y_min: f64,
    /// Largest finite y, reference line included.
    pub(super) y_max: f64,
}

/// Finite data of a whole figure.
pub(super) struct FigureData {
    /// One entry per panel, top to bottom.
    pub(super) panels: Vec<PanelData>,
    /// Smallest and largest finite t over all series.
    pub(super) x_range: (f64, f64),
}

/// Keeps the finite points of every series and checks that nothing is empty.
///
/// # Errors
///
/// [`PlotError::Empty`] for a figure without panels (naming the figure) or a
/// panel without any finite point (naming the panel's y label).
pub(super) fn prepare(fig: &Figure) -> Result<FigureData, PlotError> {
    if fig.panels.is_empty() {
        return Err(PlotError::Empty(format!(
            "figure \"{}\" has no panels",
            fig.title
        )));
    }
    let panels = fig
        .panels
        .iter()
        .map(panel_data)
        .collect::<Result<Vec<_>, _>>()?;
    let times = panels.iter().flat_map(|p| &p.series).flat_map(|s| &s.t);
    Ok(FigureData {
        x_range: extent(times.copied()),
        panels,
    })
}

/// The finite data of one panel; its y extent covers a finite reference line
/// too, so the line is always in view.
fn panel_data(panel: &Panel) -> Result<PanelData, PlotError> {
    let series: Vec<SeriesData> = panel.series.iter().map(finite_series).collect();
    if series.iter().all(|s| s.t.is_empty()) {
        return Err(PlotError::Empty(panel.y_label.clone()));
    }
    let reference = panel.reference.iter().map(|(r, _)| *r);
    let values = series.iter().flat_map(|s| s.y.iter().copied());
    let (y_min, y_max) = extent(values.chain(reference.filter(|r| r.is_finite())));
    Ok(PanelData {
        series,
        y_min,
        y_max,
    })
}

/// The points of `s` where both `t` and `y` are finite.
fn finite_series(s: &Series) -> SeriesData {
    let (t, y) =
        s.t.iter()
            .zip(&s.y)
            .filter(|(t, y)| t.is_finite() && y.is_finite())
            .map(|(&t, &y)| (t, y))
            .unzip();
    SeriesData {
        label: s.label.clone(),
        style: s.style,
        t,
        y,
    }
}

/// Smallest and largest of `values` (`(inf, -inf)` for none).
fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::tests::sine_figure;

    #[test]
    fn reference_line_widens_the_y_range() {
        let mut fig = sine_figure(300, 100, 50);
        fig.panels[0].reference = Some((5.0, String::new()));
        let data = prepare(&fig).unwrap();
        assert_eq!(data.panels[0].y_max, 5.0);
        assert!(data.panels[0].y_min < -0.9);
    }
}
