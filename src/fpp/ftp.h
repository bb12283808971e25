#pragma once
// Fourier-transform profilometry on one captured HFCF: the classical baseline.
//
// Term i of the HFCF seen by the camera is
//   (a + b cos phi_i) cos theta_i = a cos theta_i + (b/2) [cos(theta_i + phi_i) + cos(theta_i - phi_i)],
// with theta_i the (object-distorted) carrier phase. Its spectrum has a
// carrier lobe C_i ~ (a/2) e^{j theta_i} at (f_car,i, 0) and modulation lobes
// M_i ~ (b/4) e^{j(theta_i +- phi_i)} at (f_car,i, +-f_mod,i). After
// band-passing each lobe and transforming back, M_i conj(C_i) ~ e^{j phi_i}:
// the carrier, including its geometric distortion, cancels.
//
// Filter choices (see docs/ftp.md):
//  - the image mean is removed; optional apodisation with a Tukey window
//    (cosine taper over `taper` of each side) cancels in M conj(C) but, on
//    our tilted-plane tests, cost more accuracy near the edges than its
//    leakage reduction gained, so it is off by default;
//  - each carrier is located as the spectral peak within `search_radius_bins`
//    of its expected position (objects shift it), with parabolic sub-bin
//    refinement;
//  - every lobe gets a separable Hann band-pass: along the carrier axis it
//    spans half the distance to the nearest other carrier (or DC), along the
//    phase axis half the distance between the modulation lobe and the
//    carrier lobe (at least 1 bin), centred on the lobe.
// The lowest frequency's sidebands sit about one bin from its carrier, so
// FTP cannot isolate them: its low phase is unreliable, which is one reason
// the article's network beats FTP. docs/ftp.md states the measured accuracy.
#include <opencv2/core.hpp>
#include <vector>

#include "fpp/calibration.h"
#include "fpp/pattern.h"

namespace hsure::fpp {

struct FtpOptions {
  // Expected frequencies in the camera image, cycles per camera pixel, high -> low.
  std::vector<double> carrier_cycles_per_px;
  std::vector<double> modulation_cycles_per_px;
  // Camera image axis along which the fringe phase varies (rows: down the image).
  PhaseAxis axis = PhaseAxis::Rows;
  // +1 when the phase grows with the camera coordinate along `axis` for the
  // positive-frequency carrier lobe, -1 when the geometry mirrors it.
  int sideband = +1;
  double search_radius_bins = 3.0;
  double taper = 0.0;
  void Check() const;
  // Frequencies of a fringe set seen at a camera pitch ratio (projector px per camera px).
  static FtpOptions FromFringeSet(const FringeSet& set, double projector_px_per_camera_px);
  // Local frequencies and sideband at the image centre on the reference plane of a calibration.
  static FtpOptions FromCalibration(const FringeSet& set, const Calibration& calib);
};

struct FtpResult {
  std::vector<cv::Mat> wrapped;     // CV_32F in (-pi, pi], high -> low
  std::vector<cv::Mat> modulation;  // |M_i|: the modulation lobe's magnitude, (b/4) x fringe contrast in DN
  std::vector<double> carrier_found_cycles_per_px;
};

// hfcf: single-channel camera frame (any depth).
FtpResult ftp(const cv::Mat& hfcf, const FtpOptions& options);

}  // namespace hsure::fpp
