//! Lighting files and HDR environments resolved to coefficients (being written).
