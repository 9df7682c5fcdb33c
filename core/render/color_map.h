// Colour maps for scalar fields on meshes (per-vertex reconstruction error) and the colour-bar strip that goes
// with them in a figure.
//
// The default map is viridis-like: linear interpolation in sRGB between nine anchor colours of matplotlib's
// viridis (the published palette values at t = 0, 1/8, ..., 1, as listed for example by R's viridisLite). It is
// perceptually ordered: its luma (Rec. 709 weights on the sRGB values) increases monotonically from dark purple
// to yellow, so it reads correctly in greyscale print.
#pragma once

#include "absl/status/statusor.h"
#include "core/render/image.h"

namespace meshae {

// t clamped to [0, 1]; NaN maps to 0.
Rgb Viridis(double t);

// Rec. 709 luma of an sRGB colour, in [0, 255].
double Luma(Rgb c);

struct ColorBarOptions {
  int width = 128;             // whole strip, bar and labels
  int height = 640;
  int bar_width = 24;
  int margin = 16;             // empty rows above and below the bar (room for the labels)
  double min_value = 0.0;      // labels; the bar itself always spans the map's [0, 1]
  double max_value = 1.0;
  bool labels = true;          // min at the bottom, max at the top, in a built-in 5x7 digit font
  int label_scale = 2;         // pixels per font dot
  Rgb background{255, 255, 255};
  Rgb text{0, 0, 0};
};

// A vertical bar, map(1) at the top and map(0) at the bottom, optionally labelled with "%.3g" of min and max.
// InvalidArgument when the sizes are not positive, over 8192, or the bar and margins do not fit.
absl::StatusOr<Image> ColorBar(const ColorBarOptions& options = {});

}  // namespace meshae
