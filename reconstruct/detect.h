// Marker detection in one frame: threshold, connected components over runs, and
// intensity-weighted sub-pixel centroids, in one pass over the image. Elongated blobs
// (two touching markers) are split by fitting two marker images to their pixels, or
// dropped when the fit cannot tell the two apart.
#pragma once
#include <string>
#include <vector>

#include "core/detections.h"
#include "core/image.h"

namespace mocap {

struct DetectOptions {
  int threshold = 40;          // grey level (8-bit scale) a pixel must reach to be part of a blob
  int background = -1;         // grey level subtracted from each weight; -1: estimated per frame
  int min_area = 2;            // smallest blob, pixels
  int max_area = 2000;         // largest blob, pixels (bigger ones are reflections or merged)
  int rim_margin = 3;          // grey levels above the background that count in a blob's rim;
                               // -1: centroids from the thresholded pixels only
  double max_elongation = 1.5; // ratio of a blob's principal second moments above which it
                               // is split or dropped (two touching markers, or one partly
                               // hidden by another, give a biased centroid); 0: keep every shape
  int shape_min_area = 4;      // blobs smaller than this are too coarse to judge by shape
  int coarse_shape_min_area = 12;  // the same for blobs measured from their thresholded
                                   // pixels only (rim_margin -1): the threshold's cut makes
                                   // a small lone spot look elongated (a 2x3 block is 2.7)
  // An elongated blob is first fitted by two marker images (each a disc whose brightness
  // falls from its centre to its rim, the nearer hiding the farther); it is reported as
  // two markers when the fit is good and the discs hardly overlap, else dropped.
  bool split_merged = true;           // false: drop every elongated blob
  double split_max_rms = 6;           // grey levels (8-bit scale): worst RMS misfit of a split
  double split_min_separation = 0.9;  // centre distance over the sum of the two radii: closer
                                      // discs overlap, the farther one is partly hidden and
                                      // its centre is uncertain
  int significant_bits = 16;   // of a 16-bit frame's pixels: 12 for 12-bit data stored in the
                               // low bits (values 0..4095); thresholds scale with it
  bool IsValid(std::string* error) const;
};

struct DetectStats {
  int blobs = 0;           // connected components found
  int rejected_small = 0;  // below min_area
  int rejected_large = 0;  // above max_area
  int rejected_shape = 0;  // elongated beyond max_elongation and not split
  int split = 0;           // elongated blobs split into two markers
  int background = 0;      // the background level used
};

std::vector<Centroid> DetectMarkers(const Image& img, const DetectOptions& opt,
                                    DetectStats* stats = nullptr);

}  // namespace mocap
