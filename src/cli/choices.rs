//! The command line's enumerated choices, each mirroring a library enum (the same variants,
//! clap's derive here and conversions both ways: into the library's type, and from its default
//! for clap's), so the library knows nothing of clap.

macro_rules! choice {
    ($(#[$meta:meta])* $name:ident => $lib:path { $($(#[$vmeta:meta])* $variant:ident),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
        pub enum $name {
            $($(#[$vmeta])* $variant),+
        }

        impl From<$name> for $lib {
            fn from(c: $name) -> Self {
                match c {
                    $($name::$variant => <$lib>::$variant),+
                }
            }
        }

        impl From<$lib> for $name {
            fn from(c: $lib) -> Self {
                match c {
                    $(<$lib>::$variant => $name::$variant),+
                }
            }
        }
    };
}

choice! {
    /// Which field of an interlaced frame was exposed first.
    FieldOrderArg => crate::footage::FieldOrder {
        /// The even lines (0, 2, ...) first.
        Top,
        /// The odd lines (1, 3, ...) first.
        Bottom,
    }
}

choice! {
    /// How position and velocity-angle distances combine.
    CompositeArg => crate::cluster::hierarchy::Distance {
        /// The change of the pair's distance from its clip mean times the velocity angle.
        Rigid,
        /// Position times velocity angle (the paper's).
        Product,
        /// Position plus velocity angle.
        Sum,
        /// Position alone.
        Position,
        /// The rigid distance's affinity times the trajectories' self-expression and shape interaction, in a spectral embedding: rigid parts turning in depth; it counts its own groups.
        Subspace,
    }
}

choice! {
    /// The merge criterion.
    LinkageArg => crate::cluster::linkage::Linkage {
        /// Ward's minimum-variance criterion (the paper's choice, its equation 4).
        Ward,
        /// The mean dissimilarity between the two groups' members (the paper's equations 1-3).
        Average,
    }
}

choice! {
    /// How the skeleton gets its third dimension.
    DepthArg => crate::skeleton::Depth {
        /// Depth from one global ellipsoid over all features, mirrored to both sides.
        Auto,
        /// Every branch in the image plane (plane edits may turn them out of it).
        Plane,
    }
}

choice! {
    /// How the joints are placed and moved.
    RigArg => crate::skeleton::Rig {
        /// Points and angles fitted so the rig reproduces the features' tracks.
        Fitted,
        /// The paper's: groups at their centroids, rotations from each branch's direction.
        Paper,
    }
}

choice! {
    /// Which renderer draws the frames.
    RendererArg => crate::render::backend::RendererKind {
        /// Mitsuba 3, a physically based path tracer.
        Mitsuba,
        /// POV-Ray 3.7, a ray tracer.
        #[value(name = "povray")]
        PovRay,
    }
}

choice! {
    /// How the camera moves over the frames.
    CameraArg => crate::render::scene::CameraMove {
        /// A front view, like the footage, framing the plant over the whole clip.
        Fixed,
        /// A full orbit about the plant over the frame range.
        Turntable,
        /// From the front and 35 degrees above, the whole box in view: for a patch of plants.
        Overview,
    }
}

choice! {
    /// Whether the tracks are stabilised against the camera's motion.
    StabilizeArg => crate::track::Stabilize {
        /// Estimate it from the background and remove it where it is measurable.
        Auto,
        /// Take the camera as fixed.
        None,
    }
}

choice! {
    /// Which skeleton a plant is bound to.
    RetargetArg => crate::skin::retarget::Retarget {
        /// The plant's own branches, each turning about its own pivot, driven by the captured joints.
        Structure,
        /// The captured skeleton itself, fitted to the mesh, points bound to its nearest bones.
        Capture,
    }
}
