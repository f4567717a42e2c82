'use strict';
const HDR_PRESETS = {};
