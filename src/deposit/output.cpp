#include "deposit/output.hpp"

#include <fmt/format.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <iterator>
#include <numeric>
#include <stdexcept>
#include <system_error>
#include <vector>

namespace fiberstick::deposit {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Atomic write

namespace {

std::string error_text(int err) { return std::generic_category().message(err); }  // strerror, thread-safe

}  // namespace

void write_file_atomically(const fs::path& path, const std::string& contents) {
    if (!path.has_filename())
        throw std::runtime_error(fmt::format("cannot write '{}': not a file name", path.string()));
    const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
    std::string base = path.filename().string();
    base.insert(base.begin(), '.');
    base.append(".tmp.XXXXXX");
    const std::string name = (dir / base).string();
    std::vector<char> buffer(name.begin(), name.end());
    buffer.push_back('\0');
    const int fd = ::mkstemp(buffer.data());
    if (fd < 0) {
        const int err = errno;
        throw std::runtime_error(fmt::format("cannot write '{}': cannot create a temporary file in '{}': {}",
                                             path.string(), dir.string(), error_text(err)));
    }
    const std::string temporary(buffer.data());
    auto fail = [&](const char* step, int err, bool open) {
        if (open) ::close(fd);
        ::unlink(temporary.c_str());
        throw std::runtime_error(fmt::format("cannot write '{}': {} '{}' failed: {}", path.string(), step, temporary,
                                             error_text(err)));
    };
    if (::fchmod(fd, 0644) != 0) fail("fchmod of", errno, true);
    const char* data = contents.data();
    std::size_t left = contents.size();
    while (left > 0) {
        const ssize_t n = ::write(fd, data, left);
        if (n < 0) {
            if (errno == EINTR) continue;
            fail("write to", errno, true);
        }
        data += n;
        left -= std::size_t(n);
    }
    if (::fsync(fd) != 0) fail("fsync of", errno, true);
    if (::close(fd) != 0) fail("close of", errno, false);
    if (::rename(temporary.c_str(), path.c_str()) != 0) fail("rename over the target of", errno, false);
    // Make the rename itself durable (best effort: some file systems refuse to fsync a directory).
    const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
    if (dfd >= 0) {
        (void)::fsync(dfd);
        ::close(dfd);
    }
}

// ---------------------------------------------------------------------------------------------
// CSV and VTP

std::string deposit_csv(const Deposit& deposit) {
    std::string out = "id,x,y,z,radius,parent,dendrite,capture_order,position_angle,contacts\n";
    auto it = std::back_inserter(out);
    for (const DepositedParticle& p : deposit.particles()) {
        fmt::format_to(it, "{},{},{},{},{},{},{},{},{},", p.id, p.position.x(), p.position.y(),
                       p.position.z(), p.radius, p.parent, p.dendrite, p.capture_order, position_angle(p.position));
        for (std::size_t k = 0; k < p.contacts.size(); ++k) fmt::format_to(it, "{}{}", k ? ";" : "", p.contacts[k]);
        out += '\n';
    }
    return out;
}

namespace {

template <class F>
void vtk_array(std::string& out, const char* type, const char* name, std::size_t n, F value) {
    auto it = std::back_inserter(out);
    fmt::format_to(it, "        <DataArray type=\"{}\" Name=\"{}\" format=\"ascii\">\n         ", type, name);
    for (std::size_t i = 0; i < n; ++i) fmt::format_to(it, " {}", value(i));
    out += "\n        </DataArray>\n";
}

}  // namespace

std::string deposit_vtp(const Deposit& deposit, double fiber_radius, double segment_length) {
    const auto& ps = deposit.particles();
    const std::size_t n = ps.size();
    std::vector<const DepositedParticle*> children;
    for (const DepositedParticle& p : ps)
        if (p.parent != -1) children.push_back(&p);
    std::string out;
    auto it = std::back_inserter(out);
    out += "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n";
    out += "  <PolyData>\n    <FieldData>\n";
    fmt::format_to(it,
                   "      <DataArray type=\"Float64\" Name=\"fiber_radius\" NumberOfTuples=\"1\" format=\"ascii\">{}"
                   "</DataArray>\n"
                   "      <DataArray type=\"Float64\" Name=\"segment_length\" NumberOfTuples=\"1\" format=\"ascii\">{}"
                   "</DataArray>\n    </FieldData>\n",
                   fiber_radius, segment_length);
    fmt::format_to(it,
                   "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" "
                   "NumberOfPolys=\"0\">\n",
                   n, n, children.size());
    out += "      <PointData Scalars=\"radius\">\n";
    vtk_array(out, "Float64", "radius", n, [&](std::size_t i) { return ps[i].radius; });
    vtk_array(out, "Int64", "id", n, [&](std::size_t i) { return ps[i].id; });
    vtk_array(out, "Int64", "parent", n, [&](std::size_t i) { return ps[i].parent; });
    vtk_array(out, "Int64", "dendrite", n, [&](std::size_t i) { return ps[i].dendrite; });
    vtk_array(out, "Int64", "capture_order", n, [&](std::size_t i) { return ps[i].capture_order; });
    vtk_array(out, "Float64", "position_angle", n,
              [&](std::size_t i) { return position_angle(ps[i].position); });
    out += "      </PointData>\n      <Points>\n";
    out += "        <DataArray type=\"Float64\" Name=\"position\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (const DepositedParticle& p : ps)
        fmt::format_to(it, "          {} {} {}\n", p.position.x(), p.position.y(), p.position.z());
    out += "        </DataArray>\n      </Points>\n";
    if (n > 0) {
        out += "      <Verts>\n";
        vtk_array(out, "Int64", "connectivity", n, [](std::size_t i) { return i; });
        vtk_array(out, "Int64", "offsets", n, [](std::size_t i) { return i + 1; });
        out += "      </Verts>\n";
    }
    if (!children.empty()) {
        out += "      <Lines>\n";
        vtk_array(out, "Int64", "connectivity", 2 * children.size(), [&](std::size_t k) {
            const DepositedParticle& c = *children[k / 2];
            return k % 2 == 0 ? c.parent : c.id;
        });
        vtk_array(out, "Int64", "offsets", children.size(), [](std::size_t k) { return 2 * (k + 1); });
        out += "      </Lines>\n";
    }
    out += "    </Piece>\n  </PolyData>\n</VTKFile>\n";
    return out;
}

// ---------------------------------------------------------------------------------------------
// SVG

namespace {

constexpr const char* kPalette[] = {"#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f",
                                    "#edc948", "#b07aa1", "#ff9da7", "#9c755f", "#bab0ac"};
constexpr std::size_t kPaletteSize = std::size(kPalette);

// The colour of each particle: its dendrite's rank among the roots, cycling through the palette.
std::vector<const char*> dendrite_colours(const Deposit& deposit) {
    const auto& ps = deposit.particles();
    std::vector<std::size_t> rank(ps.size(), 0);
    std::size_t roots = 0;
    std::vector<const char*> colour(ps.size());
    for (const DepositedParticle& p : ps) {
        if (p.parent == -1) rank[std::size_t(p.id)] = roots++;
        colour[std::size_t(p.id)] = kPalette[rank[std::size_t(p.dendrite)] % kPaletteSize];
    }
    return colour;
}

// 1, 2 or 5 times a power of ten, at most v.
double nice_below(double v) {
    const double p = std::pow(10.0, std::floor(std::log10(v)));
    for (double m : {5.0, 2.0, 1.0})
        if (m * p <= v) return m * p;
    return p;
}

std::string svg_open(double width, double height) {
    return fmt::format(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{0:.0f}\" height=\"{1:.0f}\" viewBox=\"0 0 {0:.0f} {1:.0f}\" "
        "font-family=\"sans-serif\" font-size=\"13\">\n"
        "<rect x=\"0\" y=\"0\" width=\"{0:.0f}\" height=\"{1:.0f}\" fill=\"white\"/>\n",
        width, height);
}

void scale_bar(std::string& out, double px_per_m, double x, double y, double max_px) {
    const double um = nice_below(max_px / px_per_m * 1e6);
    const double len = um * 1e-6 * px_per_m;
    fmt::format_to(std::back_inserter(out),
                   "<line x1=\"{0:.2f}\" y1=\"{1:.2f}\" x2=\"{2:.2f}\" y2=\"{1:.2f}\" stroke=\"black\" stroke-width=\"3\"/>\n"
                   "<text x=\"{3:.2f}\" y=\"{4:.2f}\" text-anchor=\"middle\">{5:g} µm</text>\n",
                   x, y, x + len, x + 0.5 * len, y - 7.0, um);
}

void particle_circle(std::string& out, double cx, double cy, double r, const char* colour) {
    fmt::format_to(std::back_inserter(out),
                   "<circle cx=\"{:.3f}\" cy=\"{:.3f}\" r=\"{:.3f}\" fill=\"{}\" fill-opacity=\"0.9\" stroke=\"black\" "
                   "stroke-width=\"0.4\"/>\n",
                   cx, cy, r, colour);
}

// Radial extent of the picture: the fiber and every particle's outer edge.
double radial_extent(const Deposit& deposit, double fiber_radius) {
    double e = fiber_radius;
    for (const DepositedParticle& p : deposit.particles())
        e = std::max(e, std::hypot(p.position.x(), p.position.y()) + p.radius);
    return e;
}

}  // namespace

std::string svg_axial_view(const Deposit& deposit, double fiber_radius) {
    constexpr double W = 640.0, H = 640.0, margin = 50.0;
    const double s = (0.5 * W - margin) / radial_extent(deposit, fiber_radius);  // px per m
    auto X = [&](double x) { return 0.5 * W + s * x; };
    auto Y = [&](double y) { return 0.5 * H - s * y; };
    std::string out = svg_open(W, H);
    auto it = std::back_inserter(out);
    out += "<title>deposit seen along the fiber axis (x to the right with the flow, y up)</title>\n";
    fmt::format_to(it, "<circle cx=\"{:.3f}\" cy=\"{:.3f}\" r=\"{:.3f}\" fill=\"#cccccc\" stroke=\"#555555\"/>\n", X(0.0),
                   Y(0.0), s * fiber_radius);
    const auto colour = dendrite_colours(deposit);
    for (const DepositedParticle& p : deposit.particles())
        particle_circle(out, X(p.position.x()), Y(p.position.y()), s * p.radius, colour[std::size_t(p.id)]);
    out += "<line x1=\"20\" y1=\"25\" x2=\"110\" y2=\"25\" stroke=\"black\" stroke-width=\"2\"/>\n"
           "<polygon points=\"120,25 106,19 106,31\" fill=\"black\"/>\n"
           "<text x=\"20\" y=\"45\">flow</text>\n";
    scale_bar(out, s, 20.0, H - 20.0, 0.25 * W);
    out += "</svg>\n";
    return out;
}

std::string svg_upstream_view(const Deposit& deposit, double fiber_radius, double segment_length) {
    // Looking downstream (along +x) with z up: +y points to the left.
    const double half = radial_extent(deposit, fiber_radius);
    double z_lo = 0.0, z_hi = segment_length;
    for (const DepositedParticle& p : deposit.particles()) {
        z_lo = std::min(z_lo, p.position.z() - p.radius);
        z_hi = std::max(z_hi, p.position.z() + p.radius);
    }
    constexpr double size = 640.0, margin = 50.0;
    const double s = (size - 2.0 * margin) / std::max(2.0 * half, z_hi - z_lo);
    const double W = 2.0 * margin + s * 2.0 * half, H = 2.0 * margin + s * (z_hi - z_lo);
    auto X = [&](double y) { return margin + s * (half - y); };
    auto Y = [&](double z) { return H - margin - s * (z - z_lo); };
    std::string out = svg_open(W, H);
    auto it = std::back_inserter(out);
    out += "<title>deposit seen from upstream (looking along the flow: +y to the left, z up)</title>\n";
    // Depth order: particles behind the fiber (x > 0) first, then the fiber, then the rest,
    // each group from far (large x) to near.
    std::vector<const DepositedParticle*> order;
    for (const DepositedParticle& p : deposit.particles()) order.push_back(&p);
    std::stable_sort(order.begin(), order.end(), [](const DepositedParticle* a, const DepositedParticle* b) {
        return a->position.x() > b->position.x();
    });
    const auto colour = dendrite_colours(deposit);
    bool fiber_drawn = false;
    auto draw_fiber = [&] {
        fmt::format_to(it,
                       "<rect x=\"{:.3f}\" y=\"{:.3f}\" width=\"{:.3f}\" height=\"{:.3f}\" fill=\"#cccccc\" "
                       "stroke=\"#555555\"/>\n",
                       X(fiber_radius), Y(z_hi), s * 2.0 * fiber_radius, s * (z_hi - z_lo));
        fiber_drawn = true;
    };
    for (const DepositedParticle* p : order) {
        if (!fiber_drawn && p->position.x() <= 0.0) draw_fiber();
        particle_circle(out, X(p->position.y()), Y(p->position.z()), s * p->radius, colour[std::size_t(p->id)]);
    }
    if (!fiber_drawn) draw_fiber();
    for (double z : {0.0, segment_length})  // the periodic segment's ends
        fmt::format_to(it,
                       "<line x1=\"{0:.3f}\" y1=\"{2:.3f}\" x2=\"{1:.3f}\" y2=\"{2:.3f}\" stroke=\"#555555\" "
                       "stroke-dasharray=\"6,4\"/>\n",
                       margin * 0.5, W - margin * 0.5, Y(z));
    fmt::format_to(it, "<text x=\"10\" y=\"20\">seen from upstream: +y left, z up; dashed: segment ends z = 0, L</text>\n");
    scale_bar(out, s, 20.0, H - 15.0, 0.25 * W);
    out += "</svg>\n";
    return out;
}

std::string svg_angular_distribution(const DepositStatistics& st) {
    constexpr double W = 640.0, H = 380.0, left = 70.0, right = 20.0, top = 40.0, bottom = 60.0;
    const double pw = W - left - right, ph = H - top - bottom;
    const std::int64_t peak =
        std::max<std::int64_t>(1, *std::max_element(st.angle_histogram.begin(), st.angle_histogram.end()));
    const double step = std::max(1.0, nice_below(double(peak) / 4.0));
    const double y_max = step * std::ceil(double(peak) / step);
    auto X = [&](double deg) { return left + pw * deg / 180.0; };
    auto Y = [&](double count) { return top + ph * (1.0 - count / y_max); };
    std::string out = svg_open(W, H);
    auto it = std::back_inserter(out);
    out += "<title>angular distribution of the deposits around the fiber</title>\n";
    // front / sides / rear regions
    const struct { double a, b; const char* name; const char* fill; } regions[] = {
        {0.0, 60.0, "front", "#eef3fa"}, {60.0, 120.0, "sides", "#f7f7f7"}, {120.0, 180.0, "rear", "#faf0ee"}};
    const double fractions[] = {st.front_fraction, st.side_fraction, st.rear_fraction};
    for (std::size_t k = 0; k < 3; ++k) {
        const auto& r = regions[k];
        fmt::format_to(it, "<rect x=\"{:.3f}\" y=\"{:.3f}\" width=\"{:.3f}\" height=\"{:.3f}\" fill=\"{}\"/>\n", X(r.a), top,
                       X(r.b) - X(r.a), ph, r.fill);
        fmt::format_to(it, "<text x=\"{:.3f}\" y=\"{:.3f}\" text-anchor=\"middle\">{} {:.1f}%</text>\n",
                       0.5 * (X(r.a) + X(r.b)), top - 10.0, r.name, 100.0 * fractions[k]);
    }
    const int bins = DepositStatistics::kAngleBins;
    const double width = 180.0 / bins;
    for (int b = 0; b < bins; ++b) {
        const auto c = double(st.angle_histogram[std::size_t(b)]);
        fmt::format_to(it,
                       "<rect x=\"{:.3f}\" y=\"{:.3f}\" width=\"{:.3f}\" height=\"{:.3f}\" fill=\"#4e79a7\" "
                       "stroke=\"white\"/>\n",
                       X(b * width), Y(c), X(width) - X(0.0), Y(0.0) - Y(c));
    }
    // axes, ticks, labels
    fmt::format_to(it,
                   "<line x1=\"{0:.3f}\" y1=\"{1:.3f}\" x2=\"{2:.3f}\" y2=\"{1:.3f}\" stroke=\"black\"/>\n"
                   "<line x1=\"{0:.3f}\" y1=\"{1:.3f}\" x2=\"{0:.3f}\" y2=\"{3:.3f}\" stroke=\"black\"/>\n",
                   left, Y(0.0), left + pw, top);
    for (int deg = 0; deg <= 180; deg += 30)
        fmt::format_to(it,
                       "<line x1=\"{0:.3f}\" y1=\"{1:.3f}\" x2=\"{0:.3f}\" y2=\"{2:.3f}\" stroke=\"black\"/>\n"
                       "<text x=\"{0:.3f}\" y=\"{3:.3f}\" text-anchor=\"middle\">{4}</text>\n",
                       X(deg), Y(0.0), Y(0.0) + 5.0, Y(0.0) + 20.0, deg);
    for (double c = 0.0; c <= y_max + 0.5 * step; c += step)
        fmt::format_to(it,
                       "<line x1=\"{0:.3f}\" y1=\"{1:.3f}\" x2=\"{2:.3f}\" y2=\"{1:.3f}\" stroke=\"black\"/>\n"
                       "<text x=\"{3:.3f}\" y=\"{4:.3f}\" text-anchor=\"end\">{5:g}</text>\n",
                       left - 5.0, Y(c), left, left - 8.0, Y(c) + 4.0, c);
    fmt::format_to(it,
                   "<text x=\"{:.3f}\" y=\"{:.3f}\" text-anchor=\"middle\">position angle from the front stagnation line "
                   "(deg)</text>\n"
                   "<text x=\"18\" y=\"{:.3f}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {:.3f})\">particles "
                   "(of {})</text>\n",
                   left + 0.5 * pw, H - 15.0, top + 0.5 * ph, top + 0.5 * ph, st.total);
    out += "</svg>\n";
    return out;
}

}  // namespace fiberstick::deposit
