// check.cpp: the checks of the tsubuFoam cases (built and run by run.sh; C++17, no OpenFOAM).
//
//   check ergun CASE_DIR      packed bed: Ergun below U_mf (5 %), plateau at the bed weight (5 %)
//   check settling CASE_DIR   single sphere: Schiller-Naumann terminal velocity (2 %)
//   check fluidbed CASE_DIR   fluidised bed: fluid and particle VTK at the same times, in the mesh
//
// Same set-ups, formulas and tolerances as tsubu's own tests (tests/fluid_coupled.rs,
// tests/fluid_settling.rs; VALIDATION.md §3). Prints the measured values and PASS/FAIL per
// check; exit status 1 when any check fails, 2 when the output cannot be read.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

int failures = 0;

void check(bool ok, const std::string& what) {
    std::printf("  %s: %s\n", ok ? "PASS" : "FAIL", what.c_str());
    if (!ok) failures++;
}

[[noreturn]] void die(const std::string& msg) {
    std::fprintf(stderr, "check: %s\n", msg.c_str());
    std::exit(2);
}

std::string slurp(const std::string& path) {
    std::ifstream f(path);
    if (!f) die("cannot read " + path);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
}

std::string fmt(const char* f, double a) {
    char b[128];
    std::snprintf(b, sizeof b, f, a);
    return b;
}

// internalField of an ASCII OpenFOAM scalar field with `n` cells.
std::vector<double> scalarField(const std::string& path, size_t n) {
    const std::string s = slurp(path);
    size_t i = s.find("internalField");
    if (i == std::string::npos) die(path + ": no internalField");
    std::istringstream in(s.substr(i + 13));
    std::string kind;
    in >> kind;
    std::vector<double> v;
    if (kind == "uniform") {
        double x;
        in >> x;
        v.assign(n, x);
        return v;
    }
    std::string type;
    size_t count = 0;
    char paren;
    in >> type >> count >> paren;
    if (kind != "nonuniform" || count != n || paren != '(') die(path + ": unexpected internalField");
    v.resize(n);
    for (size_t k = 0; k < n; k++) in >> v[k];
    if (!in) die(path + ": short internalField");
    return v;
}

struct Particles {
    double time = NAN;
    std::vector<double> x, y, z, r;
};

// A legacy VTK file written by tsubuFoam (POINTS, radius, TimeValue).
Particles particleVtk(const std::string& path) {
    std::ifstream f(path);
    if (!f) die("cannot read " + path);
    Particles p;
    std::string line;
    while (std::getline(f, line)) {
        if (line.rfind("TimeValue", 0) == 0) {
            f >> p.time;
        } else if (line.rfind("POINTS", 0) == 0) {
            size_t n = std::strtoul(line.c_str() + 7, nullptr, 10);
            p.x.resize(n);
            p.y.resize(n);
            p.z.resize(n);
            for (size_t k = 0; k < n; k++) f >> p.x[k] >> p.y[k] >> p.z[k];
        } else if (line.rfind("SCALARS radius", 0) == 0) {
            std::getline(f, line);  // LOOKUP_TABLE
            p.r.resize(p.x.size());
            for (auto& r : p.r) f >> r;
        }
    }
    if (p.r.size() != p.x.size() || p.x.empty() || !std::isfinite(p.time))
        die(path + ": not a tsubuFoam particle file");
    return p;
}

// Rows of a whitespace-separated table, '#' lines skipped.
std::vector<std::vector<double>> table(const std::string& path) {
    std::ifstream f(path);
    if (!f) die("cannot read " + path);
    std::vector<std::vector<double>> rows;
    std::string line;
    while (std::getline(f, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream in(line);
        std::vector<double> row;
        double x;
        while (in >> x) row.push_back(x);
        if (!row.empty()) rows.push_back(row);
    }
    return rows;
}

const double PI = 3.14159265358979323846;
const double G = 9.81;

double sphereVolume(double r) { return 4.0 / 3.0 * PI * r * r * r; }

// Ergun pressure gradient (Pa/m) at void fraction e, diameter d, superficial velocity u.
double ergun(double e, double d, double rho, double mu, double u) {
    return 150.0 * (1 - e) * (1 - e) * mu * u / (e * e * e * d * d) +
           1.75 * (1 - e) * rho * u * u / (e * e * e * d);
}

int ergunCase(const std::string& dir) {
    // tests/fluid_coupled.rs: CFDEM Ergun tutorial properties, reduced.
    const double D = 1e-3, RHO_P = 2000, RHO_F = 10, MU = 1.5e-3, W = 6e-3, H = 2e-3;
    const size_t NZ = 20;
    const double DT = 5e-4;  // fluid step (controlDict)
    auto bedOf = [&](const Particles& p, double& l, double& vs) {
        l = 0;
        vs = 0;
        for (size_t k = 0; k < p.z.size(); k++) {
            l = std::max(l, p.z[k] + p.r[k]);
            vs += sphereVolume(p.r[k]);
        }
    };
    double l0, vs;
    bedOf(particleVtk(dir + "/particlesVTK/particles_0.vtk"), l0, vs);
    const double eps0 = 1 - vs / (W * W * l0);
    const double weight = vs * (RHO_P - RHO_F) * G / (W * W);
    double a = 0, b = 1;
    for (int k = 0; k < 200; k++) {
        const double m = 0.5 * (a + b);
        (ergun(eps0, D, RHO_F, MU, m) * l0 < weight ? a : b) = m;
    }
    const double umf = a;
    std::printf("ergun: settled bed L = %.5f m, eps = %.4f, buoyant weight/area = %.2f Pa, "
                "Ergun U_mf = %.5f m/s\n", l0, eps0, weight, umf);
    struct Stage {
        const char* time;
        double u;
    } stages[] = {{"0.03", 0.005}, {"0.06", 0.010}, {"0.09", 0.015}};
    for (const auto& st : stages) {
        const double t = std::atof(st.time);
        const long idx = std::lround(t / DT);
        double l, vs2;
        bedOf(particleVtk(dir + "/particlesVTK/particles_" + std::to_string(idx) + ".vtk"), l, vs2);
        const auto p = scalarField(dir + "/" + st.time + "/p", NZ);
        const auto e = scalarField(dir + "/" + st.time + "/eps", NZ);
        // Interior cells: at least 1.5 d from the floor and from the bed top.
        std::vector<size_t> cells;
        for (size_t k = 0; k < NZ; k++)
            if (k * H >= 1.5 * D && (k + 1) * H <= l - 1.5 * D) cells.push_back(k);
        if (cells.size() < 4) die("ergun: fewer than 4 interior cells");
        const size_t k0 = cells.front(), k1 = cells.back();
        double es = 0.5 * e[k0] + 0.5 * e[k1];
        for (size_t k = k0 + 1; k < k1; k++) es += e[k];
        const double epsIn = es / double(k1 - k0);
        const double dp = RHO_F * (p[k0] - p[k1]);  // p is kinematic
        const double want = ergun(epsIn, D, RHO_F, MU, st.u) * H * double(k1 - k0);
        const double rel = (dp - want) / want;
        std::printf("ergun: t = %s s, U = %.3f m/s (%.2f U_mf): interior cells %zu..%zu, eps %.4f, "
                    "dp %.3f Pa, Ergun %.3f Pa, error %+.3f %%\n",
                    st.time, st.u, st.u / umf, k0, k1, epsIn, dp, want, 100 * rel);
        check(st.u < umf, fmt("U below U_mf (%.5f m/s)", umf));
        check(std::fabs(rel) < 0.05, fmt("pressure drop within 5 %% of Ergun (%+.3f %%)", 100 * rel));
    }
    // Fluidised at 0.04 m/s from t = 0.1 s; mean over the last 0.1 s of the inlet-face pressure
    // (linear extrapolation from the two lowest cell centres, probes every fluid step).
    const double uf = 0.04;
    double sum = 0;
    int n = 0;
    for (const auto& row : table(dir + "/postProcessing/probes/0/p")) {
        if (row.size() < 3) die("ergun: short probes row");
        if (row[0] >= 0.29 - 1e-9) {
            sum += RHO_F * (1.5 * row[1] - 0.5 * row[2]);
            n++;
        }
    }
    if (n < 100) die("ergun: fewer than 100 probe rows after t = 0.29 s");
    const double dpMean = sum / n;
    double l1, vs1;
    bedOf(particleVtk(dir + "/particlesVTK/particles_780.vtk"), l1, vs1);
    const double rel = (dpMean - weight) / weight;
    std::printf("ergun: fluidised U = %.3f m/s (%.2f U_mf): mean dp over 0.29..0.39 s (%d steps) "
                "%.3f Pa vs buoyant weight/area %.3f Pa, error %+.3f %%; bed L %.5f -> %.5f m\n",
                uf, uf / umf, n, dpMean, weight, 100 * rel, l0, l1);
    check(uf > 1.5 * umf, "fluidised velocity above 1.5 U_mf");
    check(std::fabs(rel) < 0.05, fmt("plateau within 5 %% of the bed weight (%+.3f %%)", 100 * rel));
    check(l1 > l0, "the fluidised bed expands");
    return 0;
}

// Schiller-Naumann terminal velocity (fixed point, as tsubu's core and fluid_exchange.c).
double terminalVelocity(double d, double rhoP, double rhoF, double mu) {
    const double vp = PI * d * d * d / 6.0, w = (rhoP - rhoF) * vp * G;
    double u = w / (3.0 * PI * mu * d);
    for (int k = 0; k < 500; k++) {
        const double re = rhoF * d * u / mu;
        double cd = 24.0 / re * (1.0 + 0.15 * std::pow(re, 0.687));
        if (cd < 0.44) cd = 0.44;
        const double next = 0.5 * (u + std::sqrt(8.0 * w / (cd * rhoF * PI * d * d)));
        if (std::fabs((next - u) / next) < 1e-14) return next;
        u = next;
    }
    return u;
}

int settlingCase(const std::string& dir) {
    const double vt = terminalVelocity(1e-3, 2500, 998.2, 1.002e-3);
    const auto rows = table(dir + "/postProcessing/tsubu/particles.dat");
    // Mean settling speed over the last 0.1 s (the sphere is at 95 % after 0.1 s).
    const double tEnd = rows.back()[0];
    double sum = 0;
    int n = 0;
    double v01 = NAN;
    for (const auto& r : rows) {
        if (r.size() < 7 || r[1] != 1) die("settling: particles.dat rows need one particle");
        if (std::fabs(r[0] - 0.1) < 1e-9) v01 = -r[4];
        if (r[0] > tEnd - 0.1 + 1e-9) {
            sum += -r[4];
            n++;
        }
    }
    const double v = sum / n;
    const double rel = (v - vt) / vt;
    std::printf("settling: mean settling speed over the last 0.1 s %.6f m/s (at 0.1 s %.6f), "
                "Schiller-Naumann %.6f m/s (VALIDATION 0.14607), error %+.3f %%\n",
                v, v01, vt, 100 * rel);
    check(std::fabs(vt - 0.14607) < 1e-5, "reference terminal velocity 0.14607 m/s");
    check(std::fabs(rel) < 0.02, fmt("terminal velocity within 2 %% (%+.3f %%)", 100 * rel));
    check(v01 > 0.95 * vt, "95 % of the terminal velocity within 0.1 s");
    return 0;
}

int fluidbedCase(const std::string& dir) {
    // The fluid's series (foamToVTK) and the particles' series: the same times, by name.
    const std::string name = dir.substr(dir.find_last_of('/') + 1);
    const std::string fluid = slurp(dir + "/VTK/" + name + ".vtm.series");
    const std::string parts = slurp(dir + "/particlesVTK/particles.vtk.series");
    auto entries = [](const std::string& s) {
        std::vector<std::pair<std::string, double>> e;
        size_t i = 0;
        while ((i = s.find("\"name\"", i)) != std::string::npos) {
            size_t a = s.find('"', s.find(':', i) + 1) + 1, b = s.find('"', a);
            size_t t = s.find("\"time\"", b);
            double time = std::atof(s.c_str() + s.find(':', t) + 1);
            e.push_back({s.substr(a, b - a), time});
            i = b;
        }
        return e;
    };
    const auto ef = entries(fluid), ep = entries(parts);
    std::printf("fluidbed: %zu fluid VTK times (VTK/%s.vtm.series), %zu particle VTK times "
                "(particlesVTK/particles.vtk.series)\n", ef.size(), name.c_str(), ep.size());
    bool same = ef.size() == ep.size() && ef.size() >= 10;
    for (size_t k = 0; same && k < ef.size(); k++) {
        const std::string fi = ef[k].first.substr(name.size() + 1);  // <name>_<index>.vtm
        const std::string pi = ep[k].first.substr(10);                // particles_<index>.vtk
        same = fi.substr(0, fi.find('.')) == pi.substr(0, pi.find('.')) &&
               std::fabs(ef[k].second - ep[k].second) <= 1e-9;
    }
    check(same, "fluid and particle series have the same time indices and times (>= 10)");
    // Every particle file: its TimeValue, all particles inside the mesh box, count conserved.
    bool inside = true, times = true, count = true, fields = true;
    size_t n0 = 0;
    double zTop0 = 0, zTopEnd = 0;
    for (size_t k = 0; k < ep.size(); k++) {
        const Particles p = particleVtk(dir + "/particlesVTK/" + ep[k].first);
        times = times && std::fabs(p.time - ep[k].second) <= 1e-9;
        if (k == 0) n0 = p.x.size();
        count = count && p.x.size() == n0;
        double top = 0;
        for (size_t i = 0; i < p.x.size(); i++) {
            inside = inside && p.x[i] > 0 && p.x[i] < 0.02 && p.y[i] > 0 && p.y[i] < 0.004 &&
                     p.z[i] > 0 && p.z[i] < 0.08;
            top = std::max(top, p.z[i]);
        }
        if (k == 0) zTop0 = top;
        zTopEnd = top;
        // The fluid file of the same time exists and its internal mesh has eps, p, U, Ksl.
        const std::string fi = ef.size() > k ? ef[k].first : std::string();
        std::ifstream probe(dir + "/VTK/" + fi);
        inside = inside && bool(probe);
        const std::string vtu = dir + "/VTK/" + fi.substr(0, fi.find('.')) + "/internal.vtu";
        const std::string xml = slurp(vtu);
        for (const char* field : {"'eps'", "'p'", "'U'", "'Ksl'", "'fExp'"}) {
            // The initial time (0/) holds only the fields read: U, p, eps.
            if (k == 0 && (field[1] == 'K' || field[1] == 'f')) continue;
            fields = fields && xml.find(std::string("Name=") + field) != std::string::npos;
        }
    }
    check(fields, "every fluid VTK (internal.vtu) has eps, p, U (and Ksl, fExp after t = 0)");
    check(times, "each particle file's TimeValue is its series time");
    check(inside && n0 == 720, "720 particles, all inside the 20 x 4 x 80 mm mesh; fluid files present");
    check(count, "particle count conserved");
    // Fluidised at 1.6 m/s: the mean pressure at the lowest cells over the last 0.05 s carries
    // about the bed's weight (reported; a bubbling bed in a narrow column fluctuates).
    double sum = 0;
    int n = 0;
    const auto rows = table(dir + "/postProcessing/probes/0/p");
    const double tEnd = rows.back()[0];
    for (const auto& r : rows)
        if (r[0] > tEnd - 0.05) {
            sum += 1.205 * 0.5 * (r[1] + r[2]);
            n++;
        }
    const double vs = 640 * sphereVolume(0.0005) + 80 * sphereVolume(0.001);
    std::printf("fluidbed: highest particle %.4f m at t = 0, %.4f m at the end; mean pressure at "
                "the lowest cell centres over the last 0.05 s %.1f Pa (buoyant weight/area %.1f Pa)\n",
                zTop0, zTopEnd, sum / n, vs * (2500 - 1.205) * G / (0.02 * 0.004));
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: check ergun|settling|fluidbed CASE_DIR\n");
        return 2;
    }
    const std::string what = argv[1], dir = argv[2];
    if (what == "ergun") ergunCase(dir);
    else if (what == "settling") settlingCase(dir);
    else if (what == "fluidbed") fluidbedCase(dir);
    else die("unknown case " + what);
    std::printf("%s: %s\n", what.c_str(), failures ? "FAIL" : "PASS");
    return failures ? 1 : 0;
}
