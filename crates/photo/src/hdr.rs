//! HDR environment maps (Radiance .hdr, OpenEXR .exr) read into linear lat-long buffers.
