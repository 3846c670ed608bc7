//! The colours a plan's regions are drawn in: one fixed palette shared by the
//! client's renderer, its panel and legend, and the exports, so a region has the
//! same colour on screen and in a glTF file.

/// Colour (linear RGBA) of the region with index `i` of a view (its place in the
/// view's regions, sorted by key): a fixed, distinguishable palette.
pub fn region_color(i: usize) -> [f32; 4] {
    const P: [[f32; 3]; PALETTE_LEN] = [
        [0.80, 0.36, 0.30],
        [0.33, 0.60, 0.80],
        [0.45, 0.72, 0.38],
        [0.85, 0.70, 0.30],
        [0.60, 0.45, 0.75],
        [0.35, 0.75, 0.70],
        [0.85, 0.50, 0.65],
        [0.60, 0.60, 0.55],
    ];
    let c = P[i % P.len()];
    [c[0], c[1], c[2], 1.0]
}

/// Colour of tool gizmos and cut surfaces: alpha < 1, so they are ghosted (never
/// occlude the organ and never write the id buffer).
pub const GIZMO_COLOR: [f32; 4] = [0.55, 0.85, 1.0, 0.35];

/// A colour the surgeon gave a region, as sRGB bytes; plan files write it
/// `"#rrggbb"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rgb(pub [u8; 3]);

impl Rgb {
    /// Reads `#rrggbb` (six hex digits after `#`).
    pub fn parse(s: &str) -> Result<Rgb, String> {
        let hex = s
            .strip_prefix('#')
            .filter(|h| h.len() == 6 && h.bytes().all(|b| b.is_ascii_hexdigit()))
            .ok_or_else(|| format!("colour '{s}': expected #rrggbb (six hex digits)"))?;
        let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).expect("checked hex");
        Ok(Rgb([byte(0), byte(2), byte(4)]))
    }

    /// `#rrggbb`.
    pub fn hex(&self) -> String {
        let [r, g, b] = self.0;
        format!("#{r:02x}{g:02x}{b:02x}")
    }

    /// The colour in linear RGBA (opaque), as the renderer takes it.
    pub fn linear(&self) -> [f32; 4] {
        let l = |b: u8| {
            let s = b as f32 / 255.0;
            if s <= 0.04045 {
                s / 12.92
            } else {
                ((s + 0.055) / 1.055).powf(2.4)
            }
        };
        [l(self.0[0]), l(self.0[1]), l(self.0[2]), 1.0]
    }

    /// The sRGB bytes of a linear colour (alpha ignored).
    pub fn of_linear(c: [f32; 4]) -> Rgb {
        let e = |x: f32| (srgb_of_linear(x) * 255.0).round() as u8;
        Rgb([e(c[0]), e(c[1]), e(c[2])])
    }
}

/// The sRGB encoding (0..1) of a linear channel value (clamped to 0..1).
pub fn srgb_of_linear(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

impl serde::Serialize for Rgb {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.hex())
    }
}

impl<'de> serde::Deserialize<'de> for Rgb {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Rgb, D::Error> {
        let s = String::deserialize(d)?;
        Rgb::parse(&s).map_err(serde::de::Error::custom)
    }
}

/// The palette's colours, as the panel cycles a region through them.
pub const PALETTE_LEN: usize = 8;

/// The colour after `current` for a region's swatch: the next palette colour
/// (the first one after a colour not in the palette).
pub fn next_color(current: [f32; 4]) -> Rgb {
    let now = Rgb::of_linear(current);
    let at = (0..PALETTE_LEN).position(|i| Rgb::of_linear(region_color(i)) == now);
    Rgb::of_linear(region_color(at.map_or(0, |i| (i + 1) % PALETTE_LEN)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_read_and_write_as_hex_and_round_trip_through_linear() {
        let c = Rgb::parse("#c85c4D").unwrap();
        assert_eq!(c, Rgb([0xc8, 0x5c, 0x4d]));
        assert_eq!(c.hex(), "#c85c4d");
        for b in 0..=255u8 {
            let c = Rgb([b, 255 - b, b / 2]);
            assert_eq!(Rgb::of_linear(c.linear()), c);
        }
        for bad in ["c85c4d", "#c85c4", "#c85c4dd", "#g85c4d", ""] {
            let e = Rgb::parse(bad).unwrap_err();
            assert!(e.contains("#rrggbb"), "{e}");
        }
        assert_eq!(serde_json::to_string(&c).unwrap(), "\"#c85c4d\"");
        let back: Rgb = serde_json::from_str("\"#c85c4d\"").unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn the_swatch_cycles_through_the_palette() {
        let mut c = region_color(0);
        for i in 1..=PALETTE_LEN {
            let next = next_color(c);
            assert_eq!(next, Rgb::of_linear(region_color(i % PALETTE_LEN)));
            c = next.linear();
        }
        assert_eq!(
            next_color([0.0, 0.0, 0.0, 1.0]),
            Rgb::of_linear(region_color(0))
        );
    }
}
