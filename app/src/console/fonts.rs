//! The console's font, DejaVu Sans (`assets/fonts/`, Bitstream Vera licence), built into the
//! binary: egui's own default fonts are not published for egui 0.38 on the registry we build
//! from, and a console must not depend on what fonts a machine happens to have.

/// The font file, the one the renderer's pictures use.
const DEJAVU_SANS: &[u8] = render::text::DEJAVU_SANS;

/// Makes DejaVu Sans egui's proportional and monospace font.
pub fn install(ctx: &egui::Context) {
    let mut fonts = egui::FontDefinitions::empty();
    fonts.font_data.insert("dejavu".into(), std::sync::Arc::new(egui::FontData::from_static(DEJAVU_SANS)));
    for family in [egui::FontFamily::Proportional, egui::FontFamily::Monospace] {
        fonts.families.entry(family).or_default().push("dejavu".into());
    }
    ctx.set_fonts(fonts);
}
