// Stability matrix: extreme materials, sizes, speeds, adhesion and damping. Every impact must
// finish without failure, close its energy ledger and give 0 <= e <= 1.
// (validation/stability_matrix prints the same sweep as a table with solver statistics.)
#include "impact/single_impact.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace fiberstick;
using namespace fiberstick::impact;

TEST(StabilityMatrix, ExtremeCasesAreStableAndConserveEnergy) {
    ContactSolverSpec sol;  // dopri5, rtol 1e-9 (the ledger's 1e-8 needs a notch below the default 1e-8)
    sol.rtol = 1e-9;
    int n = 0, sticks = 0;
    double worst_residual = 0.0;
    for (double E : {1e6, 1e8, 1e10, 1e12})
        for (double d : {0.05e-6, 1e-6, 10e-6, 100e-6})
            for (double gamma : {0.0, 1e-3, 0.05, 1.0})
                for (double alpha : {0.0, 0.3, 1.0, 2.0})
                    for (double v : {1e-4, 1e-2, 1.0, 30.0, 300.0}) {
                        Scene s;
                        s.particle = {d, 2000.0, {E, 0.3, gamma}};
                        s.target.material = s.particle.material;
                        if (alpha > 0) s.contact.damping = DampingSpec{std::nullopt, alpha};
                        const ContactSetup c = make_contact_setup(s);
                        ImpactResult r;
                        ASSERT_NO_THROW(r = resolve_normal_impact(c, v, sol))
                            << "E " << E << " d " << d << " gamma " << gamma << " alpha " << alpha << " v " << v;
                        ASSERT_TRUE(std::isfinite(r.restitution) && std::isfinite(r.contact_time) &&
                                    std::isfinite(r.max_overlap) && std::isfinite(r.energy.residual));
                        EXPECT_GE(r.restitution, 0.0);
                        EXPECT_LE(r.restitution, 1.0 + 1e-7);
                        EXPECT_GT(r.max_overlap, 0.0);
                        // rebounds: of the initial kinetic energy; sticks: of the ledger's largest term
                        const double rel = std::abs(r.energy.residual) /
                                           (r.energy.reference);
                        EXPECT_LE(rel, 1e-8) << "E " << E << " d " << d << " gamma " << gamma << " alpha " << alpha << " v " << v;
                        worst_residual = std::max(worst_residual, rel);
                        sticks += r.outcome == Outcome::stick;
                        ++n;
                    }
    EXPECT_EQ(n, 4 * 4 * 4 * 4 * 5);
    EXPECT_GT(sticks, 0);
    EXPECT_LT(sticks, n);
    RecordProperty("worst_relative_residual", std::to_string(worst_residual));
}
