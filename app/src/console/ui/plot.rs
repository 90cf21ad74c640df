//! A small time-series plot drawn with egui's painter: `egui_plot` 0.38 is built against egui
//! 0.37 and cannot share our egui 0.38 types. Lines over a fixed time window, a symmetric
//! auto-scaled value axis with a zero line, and a legend.

use egui::{pos2, Color32, Rect, Sense, Stroke, Ui, Vec2};

/// One line: its name, colour and points `(t, value)`.
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Colour.
    pub color: Color32,
    /// Points, oldest first.
    pub points: Vec<[f64; 2]>,
}

/// The largest absolute value over the series, at least `floor`.
pub fn value_range(series: &[Series<'_>], floor: f64) -> f64 {
    series.iter().flat_map(|s| s.points.iter().map(|p| p[1].abs())).filter(|v| v.is_finite()).fold(floor, f64::max)
}

/// Maps `(t, v)` into `rect` for a window ending at `t_end`.
pub fn to_screen(rect: Rect, t_end: f64, window_s: f64, range: f64, t: f64, v: f64) -> egui::Pos2 {
    let x = rect.left() + ((t - (t_end - window_s)) / window_s) as f32 * rect.width();
    let y = rect.center().y - (v / range) as f32 * rect.height() / 2.0;
    pos2(x, y.clamp(rect.top(), rect.bottom()))
}

/// Draws a plot `height` points tall.
pub fn show(ui: &mut Ui, title: &str, series: &[Series<'_>], t_end: f64, window_s: f64, height: f32) {
    let (rect, _) = ui.allocate_exact_size(Vec2::new(ui.available_width(), height), Sense::hover());
    let painter = ui.painter_at(rect);
    let visuals = ui.visuals();
    painter.rect_filled(rect, 2.0, visuals.extreme_bg_color);
    let range = value_range(series, 0.5) * 1.1;
    let grid = Stroke::new(1.0, visuals.weak_text_color().gamma_multiply(0.4));
    painter.line_segment([pos2(rect.left(), rect.center().y), pos2(rect.right(), rect.center().y)], grid);
    for s in series {
        let points: Vec<_> = s
            .points
            .iter()
            .filter(|p| p[0] >= t_end - window_s)
            .map(|p| to_screen(rect, t_end, window_s, range, p[0], p[1]))
            .collect();
        if points.len() > 1 {
            painter.add(egui::Shape::line(points, Stroke::new(1.5, s.color)));
        }
    }
    let font = egui::FontId::proportional(11.0);
    let text = visuals.text_color();
    painter.text(rect.left_top() + Vec2::new(4.0, 2.0), egui::Align2::LEFT_TOP, title, font.clone(), text);
    painter.text(
        rect.right_top() + Vec2::new(-4.0, 2.0),
        egui::Align2::RIGHT_TOP,
        format!("±{range:.1}"),
        font.clone(),
        visuals.weak_text_color(),
    );
    let mut x = rect.left() + 4.0;
    for s in series {
        let galley = painter.layout_no_wrap(s.name.to_owned(), font.clone(), s.color);
        let w = galley.size().x;
        painter.galley(pos2(x, rect.bottom() - 14.0), galley, s.color);
        x += w + 10.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapping_puts_the_window_across_and_zero_in_the_middle() {
        let rect = Rect::from_min_size(pos2(0.0, 0.0), Vec2::new(200.0, 100.0));
        assert_eq!(to_screen(rect, 20.0, 20.0, 2.0, 0.0, 0.0), pos2(0.0, 50.0));
        assert_eq!(to_screen(rect, 20.0, 20.0, 2.0, 20.0, 2.0), pos2(200.0, 0.0));
        assert_eq!(to_screen(rect, 20.0, 20.0, 2.0, 10.0, -9.0), pos2(100.0, 100.0), "clamped");
        let s = [Series { name: "a", color: Color32::RED, points: vec![[0.0, -3.0], [1.0, f64::NAN]] }];
        assert_eq!(value_range(&s, 0.5), 3.0);
    }
}
