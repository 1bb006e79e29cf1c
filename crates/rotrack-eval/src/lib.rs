//! Tracking metrics: CLEAR MOT, Identity, HOTA, 3D point error
