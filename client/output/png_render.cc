#include "client/output/png_render.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/output/file_sink.h"
#include "client/output/frame_writers.h"

namespace sph::client {

namespace {

struct Rgb {
  uint8_t r, g, b;
};

constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kGrey{128, 128, 128};
constexpr Rgb kNanColour{200, 60, 200};  // a value that is not finite

// Viridis (matplotlib's perceptually uniform map) sampled at t = 0, 1/8, ..., 1; linear
// interpolation in between is within a few levels of the full table.
constexpr Rgb kViridis[] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},
                            {44, 113, 142}, {33, 144, 141}, {39, 173, 129},
                            {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
constexpr int kViridisSegments = static_cast<int>(std::size(kViridis)) - 1;

Rgb viridis(double t) {
  if (!(t >= 0)) t = 0;  // also NaN
  if (t > 1) t = 1;
  const double s = t * kViridisSegments;
  const int i = std::min(static_cast<int>(s), kViridisSegments - 1);
  const double u = s - i;
  const auto mix = [u](uint8_t a, uint8_t b) {
    return static_cast<uint8_t>(std::lround(a + (static_cast<double>(b) - a) * u));
  };
  const Rgb& a = kViridis[i];
  const Rgb& b = kViridis[i + 1];
  return {mix(a.r, b.r), mix(a.g, b.g), mix(a.b, b.b)};
}

// A pixel coordinate as an int, clipped to [-1, n] (one past either edge: still off the image)
// so that a huge or infinite coordinate does not overflow; NaN gives -1.
int pixel_index(double v, int n) {
  if (!(v >= -1)) return -1;
  return static_cast<int>(std::min(v, static_cast<double>(n)));
}

class Image {
 public:
  Image(int width, int height)
      : w_(width), h_(height), px_(static_cast<size_t>(width) * height * 3, 255) {}
  int width() const { return w_; }
  int height() const { return h_; }
  const std::vector<uint8_t>& pixels() const { return px_; }

  void set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    uint8_t* p = &px_[(static_cast<size_t>(y) * w_ + x) * 3];
    p[0] = c.r, p[1] = c.g, p[2] = c.b;
  }
  void hline(int x0, int x1, int y, Rgb c) {
    for (int x = x0; x <= x1; ++x) set(x, y, c);
  }
  void vline(int x, int y0, int y1, Rgb c) {
    for (int y = y0; y <= y1; ++y) set(x, y, c);
  }
  void rect(int x0, int y0, int x1, int y1, Rgb c) {
    hline(x0, x1, y0, c), hline(x0, x1, y1, c), vline(x0, y0, y1, c), vline(x1, y0, y1, c);
  }
  // A filled disc of radius r (pixels) centred at (cx, cy) in continuous pixel coordinates
  // (pixel (i, j) covers [i, i+1) x [j, j+1)); at least the pixel holding the centre.
  void disc(double cx, double cy, double r, Rgb c) {
    if (!(cx > -r - 1 && cx < w_ + r + 1 && cy > -r - 1 && cy < h_ + r + 1)) return;
    // The disc's pixel bounds, clipped to the image before they become ints (a huge radius or
    // centre would overflow int).
    const int x0 = pixel_index(std::floor(cx - r), w_), x1 = pixel_index(std::floor(cx + r), w_);
    const int y0 = pixel_index(std::floor(cy - r), h_), y1 = pixel_index(std::floor(cy + r), h_);
    const double r2 = r * r;
    for (int y = std::max(y0, 0); y <= std::min(y1, h_ - 1); ++y) {
      const double dy = y + 0.5 - cy;
      for (int x = std::max(x0, 0); x <= std::min(x1, w_ - 1); ++x) {
        const double dx = x + 0.5 - cx;
        if (dx * dx + dy * dy <= r2) set(x, y, c);
      }
    }
    if (cx >= 0 && cx < w_ && cy >= 0 && cy < h_) {
      set(static_cast<int>(std::floor(cx)), static_cast<int>(std::floor(cy)), c);
    }
  }

  // A line from (xa, ya) to (xb, yb), one pixel wide (a DDA; off-image parts skipped).
  void line(double xa, double ya, double xb, double yb, Rgb c) {
    if (!(std::isfinite(xa) && std::isfinite(ya) && std::isfinite(xb) && std::isfinite(yb))) return;
    const double steps = std::min(4.0 * (w_ + h_), std::max(std::abs(xb - xa), std::abs(yb - ya)));
    const int n = static_cast<int>(std::ceil(steps));
    for (int k = 0; k <= n; ++k) {
      const double t = n == 0 ? 0 : static_cast<double>(k) / n;
      const double x = xa + (xb - xa) * t, y = ya + (yb - ya) * t;
      if (x >= 0 && y >= 0 && x < w_ && y < h_) set(static_cast<int>(x), static_cast<int>(y), c);
    }
  }
  // A disc shaded as a sphere lit from the upper left, front (Lambert, with ambient light).
  void sphere(double cx, double cy, double r, Rgb c) {
    if (!(cx > -r - 1 && cx < w_ + r + 1 && cy > -r - 1 && cy < h_ + r + 1)) return;
    const int x0 = pixel_index(std::floor(cx - r), w_), x1 = pixel_index(std::floor(cx + r), w_);
    const int y0 = pixel_index(std::floor(cy - r), h_), y1 = pixel_index(std::floor(cy + r), h_);
    constexpr double kL[3] = {-0.40, 0.56, 0.72};  // towards the light: left, up, front
    for (int y = std::max(y0, 0); y <= std::min(y1, h_ - 1); ++y) {
      const double ny = -(y + 0.5 - cy) / r;
      for (int x = std::max(x0, 0); x <= std::min(x1, w_ - 1); ++x) {
        const double nx = (x + 0.5 - cx) / r;
        const double q = 1 - nx * nx - ny * ny;
        if (q < 0) continue;
        const double lit =
            0.35 + 0.7 * std::max(0.0, nx * kL[0] + ny * kL[1] + std::sqrt(q) * kL[2]);
        const auto shade = [lit](uint8_t v) {
          return static_cast<uint8_t>(std::clamp(std::lround(v * lit), 0L, 255L));
        };
        set(x, y, {shade(c.r), shade(c.g), shade(c.b)});
      }
    }
  }
  // A filled square `side` pixels wide around (cx, cy): small particles are drawn so, since
  // whole-pixel squares at least as wide as the spacing leave no gaps on a lattice (discs of
  // two or three pixels do, in a moire pattern).
  void square(double cx, double cy, int side, Rgb c) {
    if (!(cx > -side - 1 && cx < w_ + side + 1 && cy > -side - 1 && cy < h_ + side + 1)) return;
    const int x0 = pixel_index(std::floor(cx - 0.5 * side + 0.5), w_);
    const int y0 = pixel_index(std::floor(cy - 0.5 * side + 0.5), h_);
    for (int y = std::max(y0, 0); y < std::min(y0 + side, h_); ++y) {
      for (int x = std::max(x0, 0); x < std::min(x0 + side, w_); ++x) set(x, y, c);
    }
  }

 private:
  int w_, h_;
  std::vector<uint8_t> px_;
};

// 5 x 7 glyphs for the labels: rows top to bottom, bit 4 = leftmost column. Digits, the
// lowercase letters, and what the numbers, field names and units need.
const uint8_t* glyph(char ch) {
  static constexpr uint8_t kDigits[10][7] = {
      {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}, {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E},
      {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}, {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E},
      {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}, {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E},
      {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}, {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08},
      {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}, {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}};
  static constexpr uint8_t kLower[26][7] = {
      {0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F}, {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E},
      {0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E}, {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F},
      {0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E}, {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08},
      {0x00, 0x00, 0x0F, 0x11, 0x0F, 0x01, 0x0E}, {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11},
      {0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E}, {0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C},
      {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12}, {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E},
      {0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11}, {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11},
      {0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E}, {0x00, 0x00, 0x1E, 0x11, 0x1E, 0x10, 0x10},
      {0x00, 0x00, 0x0F, 0x11, 0x0F, 0x01, 0x01}, {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10},
      {0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E}, {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06},
      {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D}, {0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04},
      {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A}, {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11},
      {0x00, 0x00, 0x11, 0x11, 0x0F, 0x01, 0x0E}, {0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F}};
  static constexpr uint8_t kDot[7] = {0, 0, 0, 0, 0, 0x0C, 0x0C};
  static constexpr uint8_t kMinus[7] = {0, 0, 0, 0x1F, 0, 0, 0};
  static constexpr uint8_t kPlus[7] = {0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0};
  static constexpr uint8_t kP[7] = {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10};
  static constexpr uint8_t kOpen[7] = {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02};
  static constexpr uint8_t kClose[7] = {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08};
  static constexpr uint8_t kSlash[7] = {0, 0x01, 0x02, 0x04, 0x08, 0x10, 0};
  static constexpr uint8_t kCaret[7] = {0x04, 0x0A, 0x11, 0, 0, 0, 0};
  static constexpr uint8_t kEquals[7] = {0, 0, 0x1F, 0, 0x1F, 0, 0};
  static constexpr uint8_t kColon[7] = {0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0};
  if (ch >= '0' && ch <= '9') return kDigits[ch - '0'];
  if (ch >= 'a' && ch <= 'z') return kLower[ch - 'a'];
  switch (ch) {
    case '.':
      return kDot;
    case '-':
      return kMinus;
    case '+':
      return kPlus;
    case 'P':
      return kP;
    case '(':
      return kOpen;
    case ')':
      return kClose;
    case '/':
      return kSlash;
    case '^':
      return kCaret;
    case '=':
      return kEquals;
    case ':':
      return kColon;
    default:
      return nullptr;  // drawn as a blank
  }
}

constexpr int kGlyphAdvance = 6;

// Text with its top-left corner at (x, y), each glyph pixel a `scale` x `scale` block.
void draw_text(Image& img, int x, int y, const std::string& s, Rgb c, int scale = 1) {
  for (char ch : s) {
    if (const uint8_t* g = glyph(ch)) {
      for (int row = 0; row < 7; ++row) {
        for (int col = 0; col < 5; ++col) {
          if (!(g[row] & (0x10 >> col))) continue;
          for (int dy = 0; dy < scale; ++dy) {
            for (int dx = 0; dx < scale; ++dx)
              img.set(x + col * scale + dx, y + row * scale + dy, c);
          }
        }
      }
    }
    x += kGlyphAdvance * scale;
  }
}

int text_width(const std::string& s, int scale) {
  return static_cast<int>(s.size()) * kGlyphAdvance * scale - scale;
}

// The unit of a colour field, for the colour bar's label ("" when it has none).
std::string field_unit(const std::string& field) {
  if (field == "speed" || field == "vx" || field == "vy" || field == "vz") return "m/s";
  if (field == "density") return "kg/m^3";
  if (field == "pressure") return "Pa";
  return "";
}

void append_be32(std::string* s, uint32_t v) {
  const char b[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                     static_cast<char>(v >> 8), static_cast<char>(v)};
  s->append(b, 4);
}

void append_chunk(std::string* png, const char type[4], const std::string& data) {
  append_be32(png, static_cast<uint32_t>(data.size()));
  const size_t start = png->size();
  png->append(type, 4);
  png->append(data);
  const auto* p = reinterpret_cast<const Bytef*>(png->data() + start);
  append_be32(png, static_cast<uint32_t>(crc32(crc32(0, nullptr, 0), p, 4 + data.size())));
}

// The image as a PNG file: 8-bit RGB, no interlace, every row with filter 0, one IDAT.
absl::StatusOr<std::string> encode_png(const Image& img) {
  const size_t row = static_cast<size_t>(img.width()) * 3;
  std::string raw;
  raw.reserve((row + 1) * img.height());
  for (int y = 0; y < img.height(); ++y) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(img.pixels().data() + y * row), row);
  }
  uLongf packed_size = compressBound(raw.size());
  std::string packed(packed_size, '\0');
  const int z = compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
                          reinterpret_cast<const Bytef*>(raw.data()), raw.size(), 6);
  if (z != Z_OK) return absl::InternalError(absl::StrCat("png: zlib compress2 failed (", z, ")"));
  packed.resize(packed_size);

  std::string ihdr;
  append_be32(&ihdr, static_cast<uint32_t>(img.width()));
  append_be32(&ihdr, static_cast<uint32_t>(img.height()));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // depth 8, RGB, deflate, filter 0, no lace

  std::string png("\x89PNG\r\n\x1a\n", 8);
  append_chunk(&png, "IHDR", ihdr);
  append_chunk(&png, "IDAT", packed);
  append_chunk(&png, "IEND", "");
  return png;
}

// The value that colours particle i, for each known field; nullptr for an unknown name.
struct FieldSource {
  bool known = false;
  const char* needs = nullptr;  // the frame data it needs, when missing
  std::vector<float> values;
};

FieldSource field_values(const DecodedFrame& f, const std::string& name) {
  FieldSource s;
  const int64_t n = f.num_particles;
  const int dim = f.dimension;
  const auto from_velocity = [&](auto fn) {
    if (f.velocity.empty() && n > 0) {
      s.needs = "velocity";
      return;
    }
    s.values.resize(n);
    for (int64_t i = 0; i < n; ++i) s.values[i] = fn(f.velocity.data() + dim * i);
  };
  const auto from_scalar = [&](const auto& v, const char* what) {
    if (v.empty() && n > 0) {
      s.needs = what;
      return;
    }
    s.values.assign(v.begin(), v.end());
  };
  s.known = true;
  if (name == "speed") {
    from_velocity([dim](const float* v) {
      double q = 0;
      for (int a = 0; a < dim; ++a) q += static_cast<double>(v[a]) * v[a];
      return static_cast<float>(std::sqrt(q));
    });
  } else if (name == "vx") {
    from_velocity([](const float* v) { return v[0]; });
  } else if (name == "vy") {
    from_velocity([](const float* v) { return v[1]; });
  } else if (name == "vz") {
    if (dim != 3) {
      s.needs = "a 3D frame";
    } else {
      from_velocity([](const float* v) { return v[2]; });
    }
  } else if (name == "density") {
    from_scalar(f.density, "density");
  } else if (name == "pressure") {
    from_scalar(f.pressure, "pressure");
  } else if (name == "kind") {
    from_scalar(f.kind, "kind");
  } else if (name == "id") {
    from_scalar(f.id, "id");
  } else if (name == "none") {
    s.values.assign(n, 0.5f);
  } else {
    s.known = false;
  }
  return s;
}

double dot3(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
std::array<double, 3> cross3(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
std::array<double, 3> unit3(std::array<double, 3> a) {
  const double l = std::sqrt(dot3(a, a));
  if (!(l > 0) || !std::isfinite(l)) return {0, 1, 0};
  return {a[0] / l, a[1] / l, a[2] / l};
}

// A 3D frame in perspective: the camera in front of the box [blo, bhi] (on its +z side, or -y
// when `up` is z), raised and turned a little, looking at its centre; the box's corners fitted
// into the plot area. The box's edges in grey behind, then the particles far to near as shaded
// spheres `spacing` wide (or `point_size_px` at the box's centre), squares under 5 pixels.
template <typename ColourOf>
void draw_perspective(const DecodedFrame& frame, const std::array<double, 3>& blo,
                      const std::array<double, 3>& bhi, const std::array<double, 3>& up_in,
                      double spacing, double point_size_px, double plot_x, double plot_y,
                      double plot_w, double plot_h, const ColourOf& colour_of, Image* img) {
  const std::array<double, 3> up = unit3(up_in);
  const std::array<double, 3> c = {0.5 * (blo[0] + bhi[0]), 0.5 * (blo[1] + bhi[1]),
                                   0.5 * (blo[2] + bhi[2])};
  const double diag =
      std::sqrt((bhi[0] - blo[0]) * (bhi[0] - blo[0]) + (bhi[1] - blo[1]) * (bhi[1] - blo[1]) +
                (bhi[2] - blo[2]) * (bhi[2] - blo[2]));
  const std::array<double, 3> side =
      std::abs(up[2]) > 0.9 ? std::array<double, 3>{0, -1, 0} : std::array<double, 3>{0, 0, 1};
  const std::array<double, 3> across = unit3(cross3(up, side));
  const std::array<double, 3> dir =
      unit3({side[0] + 0.45 * up[0] + 0.35 * across[0], side[1] + 0.45 * up[1] + 0.35 * across[1],
             side[2] + 0.45 * up[2] + 0.35 * across[2]});
  const double distance = 1.9 * diag;  // a 35-degree lens takes in the box from here
  const std::array<double, 3> eye = {c[0] + distance * dir[0], c[1] + distance * dir[1],
                                     c[2] + distance * dir[2]};
  const std::array<double, 3> fwd = {-dir[0], -dir[1], -dir[2]};
  const std::array<double, 3> right = unit3(cross3(fwd, up));
  const std::array<double, 3> upv = cross3(right, fwd);
  // Camera coordinates: (x right, y up) / depth.
  const auto cam = [&](const std::array<double, 3>& p, double* x, double* y, double* z) {
    const std::array<double, 3> q = {p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]};
    *z = dot3(q, fwd);
    *x = dot3(q, right) / *z;
    *y = dot3(q, upv) / *z;
  };
  // Fit the box's corners.
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  std::array<std::array<double, 3>, 8> corner;
  for (int k = 0; k < 8; ++k) {
    corner[k] = {(k & 1) ? bhi[0] : blo[0], (k & 2) ? bhi[1] : blo[1], (k & 4) ? bhi[2] : blo[2]};
    double x, y, z;
    cam(corner[k], &x, &y, &z);
    xmin = std::min(xmin, x), xmax = std::max(xmax, x), ymin = std::min(ymin, y),
    ymax = std::max(ymax, y);
  }
  double f = std::min(plot_w / (xmax - xmin), plot_h / (ymax - ymin));  // px per unit x/z
  if (!(f > 0) || !std::isfinite(f)) f = 1;
  const double ox = plot_x + 0.5 * plot_w - f * 0.5 * (xmin + xmax);
  const double oy = plot_y + 0.5 * plot_h + f * 0.5 * (ymin + ymax);
  const auto screen = [&](const std::array<double, 3>& p, double* sx, double* sy, double* z) {
    double x, y;
    cam(p, &x, &y, z);
    *sx = ox + f * x;
    *sy = oy - f * y;
  };
  for (int k = 0; k < 8; ++k) {
    for (int b = 1; b < 8; b <<= 1) {
      if (k & b) continue;
      double xa, ya, za, xb, yb, zb;
      screen(corner[k], &xa, &ya, &za);
      screen(corner[k | b], &xb, &yb, &zb);
      img->line(xa, ya, xb, yb, kGrey);
    }
  }
  // Particles, far to near.
  const int64_t n = frame.num_particles;
  struct Dot {
    double z, x, y;
    int64_t i;
  };
  std::vector<Dot> dots;
  dots.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    const float* p = &frame.position[static_cast<size_t>(3 * i)];
    double x, y, z;
    screen({p[0], p[1], p[2]}, &x, &y, &z);
    if (std::isfinite(x) && std::isfinite(y) && z > 1e-9 * distance) dots.push_back({z, x, y, i});
  }
  std::stable_sort(dots.begin(), dots.end(), [](const Dot& a, const Dot& b) { return a.z > b.z; });
  const double world = spacing > 0 ? spacing : 0.01 * diag;
  for (const Dot& d : dots) {
    double px = point_size_px > 0 ? point_size_px * distance / d.z : world * f / d.z;
    px = std::clamp(px, 1.0, 0.25 * std::min(plot_w, plot_h));
    if (px < 5) {
      img->square(d.x, d.y, std::max(1, static_cast<int>(std::ceil(px * 1.05))), colour_of(d.i));
    } else {
      img->sphere(d.x, d.y, 0.5 * px, colour_of(d.i));
    }
  }
}

#define SPH_RETURN_IF_ERROR(expr)    \
  do {                               \
    const absl::Status _st = (expr); \
    if (!_st.ok()) return _st;       \
  } while (0)

}  // namespace

absl::Status render_png(const DecodedFrame& frame, const std::array<double, 3>& domain_lo,
                        const std::array<double, 3>& domain_hi, const RenderOptions& opt,
                        const std::string& path) {
  SPH_RETURN_IF_ERROR(check_decoded_frame(frame));
  const int64_t n = frame.num_particles;
  const int dim = frame.dimension;
  if (opt.width < 32 || opt.width > 8192 || opt.height < 32 || opt.height > 8192) {
    return absl::InvalidArgumentError(absl::StrCat("png: image size ", opt.width, "x", opt.height,
                                                   " is outside 32..8192 pixels"));
  }
  if (dim == 3 && (opt.view_axis < 0 || opt.view_axis > 2)) {
    return absl::InvalidArgumentError(
        absl::StrCat("png: view_axis ", opt.view_axis, " is not 0, 1 or 2"));
  }
  if (!(opt.point_size_px >= 0) || std::isinf(opt.point_size_px)) {
    return absl::InvalidArgumentError(
        absl::StrCat("png: point_size_px ", opt.point_size_px, " is not a size"));
  }
  if (std::isinf(opt.lo) || std::isinf(opt.hi) ||
      (!std::isnan(opt.lo) && !std::isnan(opt.hi) && !(opt.lo < opt.hi))) {
    return absl::InvalidArgumentError(
        absl::StrCat("png: colour range ", opt.lo, " .. ", opt.hi, " is not lo < hi"));
  }
  if (n > 0 && frame.position.empty()) {
    return absl::InvalidArgumentError("png: rendering needs positions; the frame has none");
  }
  FieldSource field = field_values(frame, opt.color_field);
  if (!field.known) {
    return absl::InvalidArgumentError(
        absl::StrCat("png: unknown colour field \"", opt.color_field,
                     "\" (speed, density, pressure, vx, vy, vz, kind, id or none)"));
  }
  if (field.needs != nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(
        "png: colour field \"", opt.color_field, "\" needs ", field.needs, "; the frame has none"));
  }
  const bool colour_bar_wanted = opt.color_field != "none";

  const bool perspective = dim == 3 && opt.perspective;
  // Screen axes: ha to the right, va up; depth along da (3D), drawn far to near.
  int ha = 0, va = 1, da = -1;
  double depth_sign = 1;  // +1: the camera is on the + side of the depth axis
  if (dim == 3) {
    da = opt.view_axis;
    if (da == 0) ha = 1, va = 2;
    if (da == 1) ha = 0, va = 2, depth_sign = -1;
  }
  const auto pos = [&](int64_t i, int a) {
    return static_cast<double>(frame.position[static_cast<size_t>(dim * i + a)]);
  };

  // The particles' bounding box (all, and fluid only when kinds are known) for the fallback
  // box and the automatic disc size.
  std::array<double, 3> all_lo, all_hi, fl_lo, fl_hi;
  all_lo.fill(std::numeric_limits<double>::infinity());
  all_hi.fill(-std::numeric_limits<double>::infinity());
  fl_lo = all_lo, fl_hi = all_hi;
  int64_t n_finite = 0, n_fluid = 0;
  for (int64_t i = 0; i < n; ++i) {
    bool finite = true;
    for (int a = 0; a < dim; ++a) finite = finite && std::isfinite(pos(i, a));
    if (!finite) continue;
    ++n_finite;
    const bool fluid = !frame.kind.empty() && frame.kind[i] == 0;
    n_fluid += fluid;
    for (int a = 0; a < dim; ++a) {
      all_lo[a] = std::min(all_lo[a], pos(i, a)), all_hi[a] = std::max(all_hi[a], pos(i, a));
      if (fluid) {
        fl_lo[a] = std::min(fl_lo[a], pos(i, a)), fl_hi[a] = std::max(fl_hi[a], pos(i, a));
      }
    }
  }

  // The box drawn, per screen axis.
  const auto box_axis = [&](int a, double* lo, double* hi) {
    *lo = domain_lo[a], *hi = domain_hi[a];
    if (std::isfinite(*lo) && std::isfinite(*hi) && *hi > *lo) return;
    if (n_finite > 0) {
      *lo = all_lo[a], *hi = all_hi[a];
    } else {
      *lo = 0, *hi = 1;
    }
    if (!(*hi > *lo)) *lo -= 0.5, *hi += 0.5;
  };
  double hlo, hhi, vlo, vhi;
  box_axis(ha, &hlo, &hhi);
  box_axis(va, &vlo, &vhi);

  // Layout: margins, a row of text on top (time and step, the colour field and its unit), the
  // colour bar panel on the right, the box fitted into the rest.
  const int margin = (opt.width >= 200 && opt.height >= 200) ? 12 : 3;
  const bool text_row = opt.width >= 300 && opt.height >= 64;
  const bool labels = colour_bar_wanted && text_row;
  const int text_scale = (opt.width >= 600 && opt.height >= 400) ? 2 : 1;
  const int row_h = text_row ? 7 * text_scale + 6 : 0;
  const int panel = !colour_bar_wanted ? 0 : labels ? 92 : (opt.width >= 96 ? 26 : 0);
  const double plot_x = margin, plot_y = margin + row_h;
  const double plot_w = std::max(1, opt.width - 2 * margin - panel);
  const double plot_h = std::max(1, opt.height - 2 * margin - row_h);
  double scale = std::min(plot_w / (hhi - hlo), plot_h / (vhi - vlo));  // px per m
  if (!(std::isfinite(scale) && scale > 0 && std::isfinite((hhi - hlo) * scale) &&
        std::isfinite((vhi - vlo) * scale))) {
    // A box too small or too large for double pixels (extents of 1e-320 m or 1e308 m): a
    // unit box instead.
    hlo = vlo = 0, hhi = vhi = 1;
    scale = std::min(plot_w, plot_h);
  }
  const double box_w = (hhi - hlo) * scale, box_h = (vhi - vlo) * scale;
  const double x0 = plot_x + 0.5 * (plot_w - box_w), y0 = plot_y + 0.5 * (plot_h - box_h);
  const auto to_px = [&](double x) { return x0 + (x - hlo) * scale; };
  const auto to_py = [&](double y) { return y0 + (vhi - y) * scale; };

  // Disc size: the mean spacing of the fluid particles (all particles when kinds are unknown
  // or there is no fluid), from their bounding box and their count.
  double diameter = opt.point_size_px;
  // NaN, negative or infinite: the automatic size (a given one is clamped below).
  if (!(diameter > 0) || !std::isfinite(diameter)) diameter = 0;
  double spacing = 0;  // m
  {
    const bool use_fluid = n_fluid > 0;
    const auto& lo = use_fluid ? fl_lo : all_lo;
    const auto& hi = use_fluid ? fl_hi : all_hi;
    const double count = static_cast<double>(use_fluid ? n_fluid : n_finite);
    // A lattice of spacing s fills a box (m_a - 1) s wide per axis, so solve
    // prod_a (L_a + s) = count s^axes for s (a few fixed-point steps from prod L_a / count).
    if (count > 1) {
      std::vector<double> extent;
      for (int a = 0; a < dim; ++a) {
        if (hi[a] > lo[a]) extent.push_back(hi[a] - lo[a]);
      }
      const double axes = static_cast<double>(extent.size());
      const auto next = [&](double s) {
        double measure = 1;
        for (double l : extent) measure *= l + s;
        return std::pow(measure / count, 1.0 / axes);
      };
      if (!extent.empty()) {
        spacing = next(0);
        for (int it = 0; it < 20; ++it) spacing = next(spacing);
      }
    }
  }
  if (diameter == 0) diameter = spacing > 0 ? spacing * scale : 0.02 * std::min(plot_w, plot_h);
  // Any size, given or computed, between a pixel and a quarter of the plot (so the square side
  // below fits an int whatever point_size_px says).
  diameter = std::clamp(diameter, 1.0, std::max(1.0, 0.25 * std::min(plot_w, plot_h)));
  const double radius = 0.5 * diameter;
  const int square_side = std::max(1, static_cast<int>(std::ceil(diameter * 1.05)));

  // Colour range.
  double lo = opt.lo, hi = opt.hi;
  if (std::isnan(lo) || std::isnan(hi)) {
    double dmin = std::numeric_limits<double>::infinity(), dmax = -dmin;
    for (float v : field.values) {
      if (std::isfinite(v)) dmin = std::min<double>(dmin, v), dmax = std::max<double>(dmax, v);
    }
    if (!(dmin <= dmax)) dmin = 0, dmax = 1;
    const bool lo_given = !std::isnan(lo), hi_given = !std::isnan(hi);
    if (!lo_given) lo = dmin;
    if (!hi_given) hi = dmax;
    if (!(hi > lo)) {
      const double base = lo_given ? lo : hi_given ? hi : lo;
      const double d = base == 0 ? 0.5 : 0.005 * std::abs(base);
      if (base == 0 && !lo_given && !hi_given) {
        lo = 0, hi = 1;  // a field that is zero everywhere (speed at rest): 0 .. 1, not -0.5 .. 0.5
      } else if (lo_given) {
        hi = lo + 2 * d;
      } else if (hi_given) {
        lo = hi - 2 * d;
      } else {
        lo -= d, hi += d;
      }
    }
  }

  // Draw order: index order in 2D; far to near (then by index) in 3D.
  std::vector<int64_t> order;
  order.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    bool finite = std::isfinite(pos(i, ha)) && std::isfinite(pos(i, va));
    if (da >= 0) finite = finite && std::isfinite(pos(i, da));
    if (finite) order.push_back(i);
  }
  if (da >= 0) {
    std::vector<double> key(static_cast<size_t>(n));
    for (int64_t i : order) key[i] = depth_sign * pos(i, da);
    std::stable_sort(order.begin(), order.end(),
                     [&key](int64_t a, int64_t b) { return key[a] < key[b]; });
  }

  Image img(opt.width, opt.height);
  const double inv_range = 1.0 / (hi - lo);
  const auto colour_of = [&](int64_t i) {
    const float v = field.values[i];
    return std::isfinite(v) ? viridis((v - lo) * inv_range) : kNanColour;
  };
  if (perspective) {
    std::array<double, 3> blo, bhi;
    for (int a = 0; a < 3; ++a) box_axis(a, &blo[a], &bhi[a]);
    draw_perspective(frame, blo, bhi, opt.up, spacing, opt.point_size_px, plot_x, plot_y, plot_w,
                     plot_h, colour_of, &img);
  } else {
    for (int64_t i : order) {
      if (diameter < 5) {
        img.square(to_px(pos(i, ha)), to_py(pos(i, va)), square_side, colour_of(i));
      } else {
        img.disc(to_px(pos(i, ha)), to_py(pos(i, va)), radius, colour_of(i));
      }
    }
    // The domain box, over the particles so that its extent always shows.
    const int bx0 = pixel_index(std::floor(x0), opt.width);
    const int by0 = pixel_index(std::floor(y0), opt.height);
    const int bx1 = std::max(bx0, pixel_index(std::ceil(x0 + box_w), opt.width) - 1);
    const int by1 = std::max(by0, pixel_index(std::ceil(y0 + box_h), opt.height) - 1);
    img.rect(bx0, by0, bx1, by1, kGrey);
  }

  // Colour bar: lo at the bottom, hi at the top, ticks (and five labels when there is room).
  if (panel > 0) {
    const int cx0 = opt.width - panel + 4, cx1 = cx0 + 15;
    const int cy0 = margin + row_h + 4, cy1 = opt.height - margin - 5;
    for (int y = cy0; y <= cy1; ++y) {
      img.hline(cx0, cx1, y, viridis(static_cast<double>(cy1 - y) / std::max(1, cy1 - cy0)));
    }
    img.rect(cx0 - 1, cy0 - 1, cx1 + 1, cy1 + 1, kBlack);
    const int ticks = labels && cy1 - cy0 >= 80 ? 4 : 1;
    for (int k = 0; k <= ticks; ++k) {
      const int y = cy1 - static_cast<int>(std::lround(static_cast<double>(cy1 - cy0) * k / ticks));
      img.hline(cx1 + 2, cx1 + 5, y, kBlack);
      if (labels) {
        draw_text(img, cx1 + 8, y - 3, absl::StrFormat("%.4g", lo + (hi - lo) * k / ticks), kBlack);
      }
    }
  }
  // The text row: the frame's time and step on the left, the colour field and its unit on the
  // right (above the colour bar), as far as they fit.
  if (text_row) {
    const std::string when =
        absl::StrFormat("t = %.6g s   step %d", frame.header.time(), frame.header.step());
    std::string what;
    if (colour_bar_wanted) {
      const std::string unit = field_unit(opt.color_field);
      what = unit.empty() ? opt.color_field : opt.color_field + " (" + unit + ")";
    }
    int scale = text_scale;
    const int room = opt.width - 2 * margin;
    if (text_width(when, scale) + text_width(what, scale) + 4 * kGlyphAdvance * scale > room) {
      scale = 1;
    }
    const int right = opt.width - margin - text_width(what, scale);
    const bool when_fits = text_width(when, scale) +
                               (what.empty() ? 0 : text_width(what, scale) + 3 * kGlyphAdvance) <=
                           room;
    if (when_fits) draw_text(img, margin, margin, when, kBlack, scale);
    if (!what.empty() && right >= margin) draw_text(img, right, margin, what, kBlack, scale);
  }

  absl::StatusOr<std::string> png = encode_png(img);
  if (!png.ok()) return png.status();
  output_internal::FileSink sink(path);
  SPH_RETURN_IF_ERROR(sink.open());
  sink.write(*png);
  return sink.close();
}

}  // namespace sph::client
