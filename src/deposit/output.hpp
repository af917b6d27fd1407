#pragma once
// Deposit outputs: CSV table, VTK PolyData for ParaView, SVG pictures written directly, and an
// atomic file write (a reader never sees a half-written file). Deterministic: same deposit,
// same bytes. Particles are coloured by dendrite (a fixed palette cycling in root order).
#include "deposit/deposit.hpp"
#include "deposit/statistics.hpp"

#include <filesystem>
#include <string>

namespace fiberstick::deposit {

// Writes to a temporary file in the same directory, fsyncs it and renames it over `path`.
// On any error the temporary is removed and std::runtime_error names the path and the cause.
void write_file_atomically(const std::filesystem::path& path, const std::string& contents);

// Header id,x,y,z,radius,parent,dendrite,capture_order,position_angle,contacts (SI, angle in
// rad, contacts as ids joined by ';'); one row per particle, numbers in the shortest form that
// reads back exactly.
std::string deposit_csv(const Deposit& deposit);

// ASCII VTK XML PolyData: one point (and one Verts cell) per particle with PointData radius
// (Float64), id, parent, dendrite, capture_order (Int64), position_angle (Float64); a Lines cell
// per parent-child link (a link across z = 0/L is drawn through the segment); FieldData
// fiber_radius and segment_length.
std::string deposit_vtp(const Deposit& deposit, double fiber_radius, double segment_length);

// Looking along the fiber axis: x to the right (the flow, arrow), y up; fiber circle, one
// circle per particle, scale bar in um.
std::string svg_axial_view(const Deposit& deposit, double fiber_radius);
// Seen from upstream: y horizontally, z vertically; the fiber segment as a band, one circle per particle.
std::string svg_upstream_view(const Deposit& deposit, double fiber_radius, double segment_length);
// Bar chart of the 18 position-angle bins.
std::string svg_angular_distribution(const DepositStatistics& statistics);

}  // namespace fiberstick::deposit
