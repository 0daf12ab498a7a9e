#include "core/frame.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cg {

Box Box::orthogonal(double lx, double ly, double lz) {
    Box b;
    b.matrix = {lx, 0, 0, 0, ly, 0, 0, 0, lz};
    return b;
}

bool Box::is_orthogonal() const {
    return matrix[1] == 0 && matrix[2] == 0 && matrix[3] == 0 && matrix[5] == 0 && matrix[6] == 0 &&
           matrix[7] == 0;
}

double Box::volume() const {
    const auto& m = matrix;
    return std::abs(m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                    m[2] * (m[3] * m[7] - m[4] * m[6]));
}

std::array<double, 6> Box::lengths_angles() const {
    auto row = [&](int i) {
        return std::array<double, 3>{matrix[3 * i], matrix[3 * i + 1], matrix[3 * i + 2]};
    };
    auto dot = [](const std::array<double, 3>& u, const std::array<double, 3>& v) {
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    };
    auto a = row(0), b = row(1), c = row(2);
    double la = std::sqrt(dot(a, a)), lb = std::sqrt(dot(b, b)), lc = std::sqrt(dot(c, c));
    auto angle = [&](const std::array<double, 3>& u, const std::array<double, 3>& v, double lu,
                     double lv) {
        if (lu == 0 || lv == 0) return 90.0;
        return std::acos(std::clamp(dot(u, v) / (lu * lv), -1.0, 1.0)) * 180.0 / std::numbers::pi;
    };
    return {la, lb, lc, angle(b, c, lb, lc), angle(a, c, la, lc), angle(a, b, la, lb)};
}

const std::vector<double>* Frame::extra(const std::string& name) const {
    for (std::size_t i = 0; i < extra_names.size(); ++i)
        if (extra_names[i] == name) return &extras[i];
    return nullptr;
}

void Frame::clear() {
    // Keep the arrays' capacity: readers refill the same Frame for every step.
    step = -1;
    time.reset();
    box.reset();
    natoms = 0;
    ids.clear();
    types.clear();
    molecules.clear();
    masses.clear();
    names.clear();
    residues.clear();
    positions.clear();
    velocities.clear();
    forces.clear();
    images.clear();
    wrapped = true;
    extra_names.clear();
    residues.clear();
    for (auto& e : extras)
        e.clear();
    extras.clear();
    precision.reset();
}

} // namespace cg
