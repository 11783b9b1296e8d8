// Quick-look PNG renders of one decoded frame: the particles as filled discs (squares when
// under 5 pixels wide) coloured by a field through a viridis-like colour map, the domain box
// outline, a colour bar with its range, and a row of text with the frame's time and step and
// the colour field with its unit. Self-contained (zlib only); the same frame and options always
// give the same bytes.
#pragma once

#include <array>
#include <cmath>
#include <string>

#include "absl/status/status.h"
#include "client/frame_decoder.h"

namespace sph::client {

struct RenderOptions {
  // Image size, pixels; each in [32, 8192].
  int width = 800, height = 600;
  // What colours the particles: "speed" (|v|, m/s), "density" (kg/m^3), "pressure" (Pa), "vx",
  // "vy", "vz" (m/s; vz only in 3D), "kind" (0 fluid, 1 solid), "id", or "none" (one colour,
  // no colour bar).
  std::string color_field = "speed";
  // Colour range in the field's unit; NAN = the data's minimum / maximum (a field that is zero
  // everywhere: 0 .. 1; another constant c: c -/+ 0.5 %). lo < hi when both are given.
  double lo = NAN, hi = NAN;
  // 3D only: a perspective view (the default) from in front of the domain, raised and turned a
  // little, the particles shaded spheres drawn far to near, `up` pointing up the image; false:
  // a flat projection along view_axis.
  bool perspective = true;
  std::array<double, 3> up = {0, 1, 0};  // (need not be unit length; zero = y)
  // 3D, perspective false: the axis the view looks along. 2: x right, y up, seen from +z; 1: x
  // right, z up, seen from -y; 0: y right, z up, seen from +x. Nearer particles are drawn over
  // farther ones.
  int view_axis = 2;
  // Disc diameter, pixels; 0 = from the particles' mean spacing (their bounding box over their
  // count) so that neighbours about touch.
  double point_size_px = 0;
};

// Renders `frame` into an 8-bit RGB PNG at `path` (written atomically: temporary file and
// rename). White background; the domain box [domain_lo, domain_hi] (m; components past the
// frame's dimension ignored) outlined in grey and fitted into the image with equal scale on
// both axes, y up; particles outside it are drawn too, as far as the image reaches. Where the
// box is empty or not finite on a drawn axis the particles' bounding box is used instead. The
// colour bar on the right runs from lo (bottom) to hi (top) with five labelled ticks; the row
// on top reads "t = 0.5 s   step 1234" on the left and "pressure (Pa)" on the right (text
// twice as large from 600 x 400 on; left out where it does not fit).
//
// Errors: INVALID_ARGUMENT for an inconsistent frame, a frame without positions, an unknown
// color_field or one whose data the frame lacks (naming it, e.g. "speed" needs velocity), bad
// sizes, lo >= hi, a view_axis outside 0..2 or a negative point size; PERMISSION_DENIED /
// DATA_LOSS naming the path when the file cannot be written.
absl::Status render_png(const DecodedFrame& frame, const std::array<double, 3>& domain_lo,
                        const std::array<double, 3>& domain_hi, const RenderOptions& options,
                        const std::string& path);

}  // namespace sph::client
