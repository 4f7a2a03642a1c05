//! # validate: end-to-end accuracy of the imaging system against ground truth
