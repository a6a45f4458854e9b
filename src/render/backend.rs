//! Which renderer a render uses, as resolved options hold it: [`Backend`], one of the
//! [`Renderer`] implementations with its program and template, and [`RendererKind`], the bare
//! choice a command line or a manifest makes.

use crate::render::mitsuba::Mitsuba;
use crate::render::povray::PovRay;
use crate::render::renderer::Renderer;
use crate::render::template::SceneTemplate;

/// Which renderer, and how to run it.
#[derive(Debug, Clone, PartialEq)]
pub enum Backend {
    Mitsuba(Mitsuba),
    PovRay(PovRay),
}

/// Which renderer (a template is for, a manifest names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RendererKind {
    Mitsuba,
    #[serde(rename = "povray")]
    PovRay,
}

impl RendererKind {
    /// The placeholders a scene template for this renderer must hold.
    pub fn placeholders(self) -> &'static [&'static str] {
        match self {
            RendererKind::Mitsuba => crate::render::mitsuba::PLACEHOLDERS,
            RendererKind::PovRay => crate::render::povray::PLACEHOLDERS,
        }
    }
}

impl Default for Backend {
    fn default() -> Self {
        Backend::default_for(RendererKind::PovRay)
    }
}

impl Backend {
    /// The renderer `kind` by its default program (and variant), with windcap's template.
    pub fn default_for(kind: RendererKind) -> Self {
        match kind {
            RendererKind::Mitsuba => Backend::Mitsuba(Mitsuba::default()),
            RendererKind::PovRay => Backend::PovRay(PovRay::default()),
        }
    }

    /// Which renderer this is.
    pub fn kind(&self) -> RendererKind {
        match self {
            Backend::Mitsuba(_) => RendererKind::Mitsuba,
            Backend::PovRay(_) => RendererKind::PovRay,
        }
    }

    /// The renderer, behind its interface.
    pub fn renderer(&self) -> &dyn Renderer {
        match self {
            Backend::Mitsuba(m) => m,
            Backend::PovRay(p) => p,
        }
    }

    /// The user's scene template, where one replaces windcap's.
    pub fn template(&self) -> Option<&SceneTemplate> {
        match self {
            Backend::Mitsuba(m) => m.template.as_ref(),
            Backend::PovRay(p) => p.template.as_ref(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windcaps_own_templates_hold_every_placeholder_their_renderer_fills() {
        let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        for (kind, file) in [(RendererKind::Mitsuba, "mitsuba.xml"), (RendererKind::PovRay, "povray.pov")] {
            let backend = Backend::default_for(kind);
            assert_eq!(backend.kind(), kind);
            assert_eq!(backend.renderer().placeholders(), kind.placeholders());
            let template = SceneTemplate::read(&scenes.join(file), kind.placeholders()).unwrap();
            assert!(template.text.contains("{{origin}}"), "{file}");
        }
        assert_eq!(Backend::default().renderer().name(), "povray");
        assert_eq!(Backend::default_for(RendererKind::Mitsuba).renderer().name(), "mitsuba");
    }
}
