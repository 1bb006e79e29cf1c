//! Kalman filters, track lifecycle, IoU costs and linear assignment
