//! Drawing: walks a [`FigurePlan`] and draws it with plotters.
//!
//! Every decision (ranges, sizes, formats, drawing order, line widths) has
//! been made by the planning step in [`super::layout`]; this file only turns
//! the plan into plotters calls.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::data::FigureData;
use super::layout::{
    plan_figure, FigurePlan, PanelPlan, Trace, LEFT_MARGIN, PANEL_GAP, RIGHT_MARGIN, TITLE_BAND,
    X_BAND,
};
use super::legend::draw_legend;
use super::text::{text_style, DESC_PX, FONT, TICK_PX};
use super::{Figure, REFERENCE_COLOR};

/// A panel's chart: the panel's data coordinates mapped onto its plot area.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Plans `fig` (with its finite `data` and panel `heights`) for `root` and
/// draws it there.
///
/// # Errors
///
/// A message when planning fails (a range cannot be mapped to pixels, a
/// font cannot be loaded) or plotters fails to draw.
pub(super) fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    data: &FigureData,
    heights: &[u32],
) -> Result<(), String> {
    let measure = |text: &str, px: u32| text_width(root, text, px);
    let plan = plan_figure(fig, data, heights, root.dim_in_pixel().0, &measure)?;
    draw_plan(root, &plan).map_err(|e| e.to_string())
}

/// Width in pixels of `text` at `px` pixels, as `area` would draw it.
fn text_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    px: u32,
) -> Result<u32, String> {
    let (w, _) = area
        .estimate_text_size(text, &text_style(px))
        .map_err(|e| e.to_string())?;
    Ok(w)
}

/// Draws a planned figure on `root`: white background, title, then the
/// panels top to bottom.
fn draw_plan<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    plan: &FigurePlan,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (title_area, rest) = root.split_vertically(TITLE_BAND);
    draw_title(&title_area, plan)?;
    for (area, panel) in panel_areas(rest, &plan.panels).iter().zip(&plan.panels) {
        draw_panel(area, plan, panel)?;
    }
    Ok(())
}

/// Draws the title centred in the title band.
fn draw_title<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plan: &FigurePlan,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let style = (FONT, plan.title_px)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    let (width, _) = area.dim_in_pixel();
    area.draw_text(
        &plan.title,
        &style,
        (width as i32 / 2, TITLE_BAND as i32 / 2),
    )
}

/// Cuts `rest` (the image below the title band) into one area per panel:
/// each panel its planned height, the bottom one whatever is left.
fn panel_areas<DB: DrawingBackend>(
    mut rest: DrawingArea<DB, Shift>,
    panels: &[PanelPlan],
) -> Vec<DrawingArea<DB, Shift>> {
    let mut areas = Vec::with_capacity(panels.len());
    for panel in panels.iter().take(panels.len().saturating_sub(1)) {
        let (top, bottom) = rest.split_vertically(panel.height);
        areas.push(top);
        rest = bottom;
    }
    areas.push(rest);
    areas
}

/// Draws one panel in its `area`: grid, axes and labels, frame, reference
/// line, series and legend, in that order (later ones on top).
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    plan: &FigurePlan,
    panel: &PanelPlan,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = build_chart(area, plan, panel)?;
    draw_mesh(&mut chart, plan, panel)?;
    draw_frame(&chart, plan.x_range, panel.y_range)?;
    if let Some(r) = panel.reference {
        draw_reference(&mut chart, plan.x_range, r)?;
    }
    for trace in &panel.traces {
        draw_trace(&mut chart, trace)?;
    }
    if let Some(legend) = &panel.legend {
        draw_legend(&chart.plotting_area().strip_coord_spec(), legend)?;
    }
    Ok(())
}

/// Lays out the panel's chart in `area`: margins, y label area shared by all
/// panels, and the x-label band for the bottom panel only.
fn build_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    plan: &FigurePlan,
    panel: &PanelPlan,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (x, y) = (plan.x_range, panel.y_range);
    ChartBuilder::on(area)
        .margin_top(PANEL_GAP)
        .margin_left(LEFT_MARGIN)
        .margin_right(RIGHT_MARGIN)
        .y_label_area_size(plan.y_area)
        .x_label_area_size(if panel.x_axis { X_BAND } else { 0 })
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
}

/// Draws the grid, the axes, the tick labels and the axis labels (the x
/// label only on the panel that carries the x axis).
fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    plan: &FigurePlan,
    panel: &PanelPlan,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let y_fmt = |v: &f64| panel.y_format.format(*v);
    let x_fmt = |v: &f64| plan.x_format.format(*v);
    let mut mesh = chart.configure_mesh();
    mesh.x_labels(plan.x_labels)
        .y_labels(panel.y_labels)
        .max_light_lines(0)
        .bold_line_style(BLACK.mix(0.12))
        .axis_style(BLACK.mix(0.75))
        .label_style(text_style(TICK_PX))
        .axis_desc_style(text_style(DESC_PX))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .y_desc(panel.y_label.as_str());
    if panel.x_axis {
        mesh.x_desc(plan.x_label.as_str());
    }
    mesh.draw()
}

/// Draws a frame round the plot area, so panels without an x axis still
/// read as closed boxes.
fn draw_frame<DB: DrawingBackend>(
    chart: &Chart<'_, DB>,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart.plotting_area().draw(&Rectangle::new(
        [(x.0, y.0), (x.1, y.1)],
        BLACK.mix(0.75).stroke_width(1),
    ))
}

/// Draws the reference line at `y = r` across the x range, dashed so it
/// never looks like a data series.
fn draw_reference<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x: (f64, f64),
    r: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart.draw_series(DashedLineSeries::new(
        [(x.0, r), (x.1, r)],
        10,
        6,
        REFERENCE_COLOR.stroke_width(2),
    ))?;
    Ok(())
}

/// Draws one series as a polyline in its style, at its planned width.
fn draw_trace<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    trace: &Trace,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let line = ShapeStyle {
        stroke_width: trace.stroke_width,
        ..trace.style.line_style()
    };
    chart.draw_series(LineSeries::new(trace.points.iter().copied(), line))?;
    Ok(())
}
