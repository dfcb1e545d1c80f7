//! Domain types shared by every crate: identifiers, maneuvers, pair kinds, vehicle classes.
//!
//! Each type carries its invariant (a `SectionId` is not a `LaneId`) and its stable text
//! form, the one used in the database, the ground-truth files and the HTTP API.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The text of a value did not name any variant of the type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} {value:?} (expected one of: {expected})")]
pub struct ParseEnumError {
    pub kind: &'static str,
    pub value: String,
    pub expected: &'static str,
}

macro_rules! text_enum {
    (
        $(#[$meta:meta])*
        $name:ident, $kind:literal { $($(#[$vmeta:meta])* $variant:ident => $text:literal),+ $(,)? }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub enum $name {
            $($(#[$vmeta])* #[serde(rename = $text)] $variant),+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The stable text form (database, files, API).
            pub const fn as_str(self) -> &'static str {
                match self { $($name::$variant => $text),+ }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $name {
            type Err = ParseEnumError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($text => Ok($name::$variant),)+
                    _ => Err(ParseEnumError {
                        kind: $kind,
                        value: s.to_string(),
                        expected: concat!($($text, " "),+),
                    }),
                }
            }
        }
    };
}

text_enum!(
    /// What a vehicle did at the intersection (the paper's labels, plus U-turns).
    Maneuver, "maneuver" {
        /// Going straight (GS).
        GoingStraight => "GS",
        /// Turning left (TL).
        TurningLeft => "TL",
        /// Turning right (TR).
        TurningRight => "TR",
        /// U-turn.
        UTurn => "U",
    }
);

text_enum!(
    /// The kind of an interacting pair; the first vehicle of a pair has the first maneuver
    /// named by the kind (the GS vehicle of a GS-TL pair).
    PairKind, "pair kind" {
        GsTl => "GS-TL",
        TlTr => "TL-TR",
        Other => "OTHER",
    }
);

text_enum!(
    /// Vehicle class as detected or simulated.
    VehicleClass, "vehicle class" {
        Car => "car",
        Van => "van",
        Truck => "truck",
        Bus => "bus",
        Motorcycle => "motorcycle",
    }
);

impl PairKind {
    /// The kind of a pair of maneuvers, and whether the two must be swapped so that the
    /// first vehicle has the kind's first maneuver.
    pub fn of(a: Maneuver, b: Maneuver) -> (PairKind, bool) {
        use Maneuver::*;
        match (a, b) {
            (GoingStraight, TurningLeft) => (PairKind::GsTl, false),
            (TurningLeft, GoingStraight) => (PairKind::GsTl, true),
            (TurningLeft, TurningRight) => (PairKind::TlTr, false),
            (TurningRight, TurningLeft) => (PairKind::TlTr, true),
            _ => (PairKind::Other, false),
        }
    }
}

macro_rules! id_newtype {
    ($(#[$meta:meta])* $name:ident($inner:ty)) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(transparent)]
        pub struct $name(pub $inner);

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                self.0.fmt(f)
            }
        }
    };
}

id_newtype!(
    /// A road section: 0 is the intersection box (as in NGSIM), arms are numbered from 1.
    SectionId(u32)
);
id_newtype!(
    /// A lane within a section, numbered from 1 at the centre line outwards; 0 = none
    /// (inside the intersection box, or off the lanes).
    LaneId(u32)
);
id_newtype!(
    /// A vehicle track, unique within its recording.
    TrackId(i64)
);
id_newtype!(
    /// A recording (one processed video), unique within a database.
    RecordingId(i64)
);

/// A track's id across the whole database, as the API names it: `recording × 10⁶ +
/// track` (track 17 of recording 3 is 3000017), so it stays a plain, readable integer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct GlobalTrackId(pub i64);

impl GlobalTrackId {
    /// Track ids within a recording lie in `1..SPAN`.
    pub const SPAN: i64 = 1_000_000;

    pub fn new(recording: RecordingId, track: TrackId) -> GlobalTrackId {
        GlobalTrackId(recording.0 * Self::SPAN + track.0)
    }

    /// The recording and the track within it; `None` for a number no track can have.
    pub fn split(self) -> Option<(RecordingId, TrackId)> {
        let (r, t) = (self.0.div_euclid(Self::SPAN), self.0.rem_euclid(Self::SPAN));
        (r >= 1 && t >= 1).then_some((RecordingId(r), TrackId(t)))
    }
}

impl fmt::Display for GlobalTrackId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

impl SectionId {
    /// The intersection box.
    pub const INTERSECTION: SectionId = SectionId(0);
}

impl LaneId {
    /// No lane (inside the intersection box).
    pub const NONE: LaneId = LaneId(0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_forms_round_trip() {
        for m in Maneuver::ALL {
            assert_eq!(m.as_str().parse::<Maneuver>().unwrap(), *m);
        }
        for k in PairKind::ALL {
            assert_eq!(k.as_str().parse::<PairKind>().unwrap(), *k);
        }
        for c in VehicleClass::ALL {
            assert_eq!(c.as_str().parse::<VehicleClass>().unwrap(), *c);
        }
        assert_eq!(
            serde_json::to_string(&Maneuver::TurningLeft).unwrap(),
            "\"TL\""
        );
    }

    #[test]
    fn global_track_ids_split_back() {
        let g = GlobalTrackId::new(RecordingId(3), TrackId(17));
        assert_eq!(g.0, 3_000_017);
        assert_eq!(g.split(), Some((RecordingId(3), TrackId(17))));
        assert_eq!(GlobalTrackId(17).split(), None);
        assert_eq!(GlobalTrackId(3_000_000).split(), None);
        assert_eq!(GlobalTrackId(-5).split(), None);
    }

    #[test]
    fn unknown_text_names_the_choices() {
        let err = "XX".parse::<Maneuver>().unwrap_err();
        assert!(err.to_string().contains("GS TL TR U"), "{err}");
    }

    #[test]
    fn pair_kind_orders_the_vehicles() {
        use Maneuver::*;
        assert_eq!(
            PairKind::of(TurningLeft, GoingStraight),
            (PairKind::GsTl, true)
        );
        assert_eq!(
            PairKind::of(TurningLeft, TurningRight),
            (PairKind::TlTr, false)
        );
        assert_eq!(
            PairKind::of(GoingStraight, GoingStraight).0,
            PairKind::Other
        );
    }
}
