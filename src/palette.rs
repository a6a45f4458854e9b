//! The group palette: one colour per terminal group, shared by every picture and by the USD
//! replica's display colours, so a group looks the same everywhere.

/// A colour per group, well apart for the first dozen.
pub fn group_colour(g: usize) -> [u8; 3] {
    const PALETTE: [[u8; 3]; 12] = [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
        [250, 190, 212],
        [0, 128, 128],
        [170, 110, 40],
    ];
    PALETTE[g % PALETTE.len()]
}
