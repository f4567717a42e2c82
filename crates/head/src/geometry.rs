//! Normals of the whole head. Work in progress.
