//! The person matte (selfie segmentation). Work in progress.
