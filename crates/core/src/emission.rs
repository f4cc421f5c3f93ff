//! The exhaust species drivelab integrates from emission maps, shared by the engine model that
//! writes their masses and the summary that reports them.

/// (key in vehicle files and summaries, the signal of its mass since the start, kg).
pub const SPECIES: [(&str, &str); 4] = [
    ("nox", "Engine_NOxMass_kg"),
    ("pm", "Engine_PMMass_kg"),
    ("hc", "Engine_HCMass_kg"),
    ("co", "Engine_COMass_kg"),
];
