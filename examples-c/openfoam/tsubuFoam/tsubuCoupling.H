/*---------------------------------------------------------------------------*\
    tsubuCoupling.H: the particle phase of tsubuFoam, through the C ABI of tsubu
    (include/tsubu.h). Written for tsubu; not derived from CFDEMcoupling/LIGGGHTS.

    The DEM world is replicated: every MPI rank creates the same world from the same scene
    file and steps it with the same forces, so every rank holds the same bits (tsubu is
    deterministic). Each rank locates the particles in its own part of the mesh
    (fvMesh::findCell); a particle belongs to the lowest rank that finds it. The fluid
    samples at the particles (cell values of U, eps and grad p of the particle's cell) are
    summed over the ranks (owners contribute, others give zero: exact), so every rank
    applies the same forces. Void fraction and cell sources are computed per rank for its
    own cells (particles of other ranks have cell -1).
\*---------------------------------------------------------------------------*/

#ifndef tsubuCoupling_H
#define tsubuCoupling_H

#include "fvCFD.H"
#include "OFstream.H"
#include "tsubu.h"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace Foam
{

//- tsubu runs under OpenFOAM's floating-point traps (FOAM_SIGFPE): it raises no invalid,
//  division-by-zero or overflow flag (tested by ffi/tests/c_abi.rs under the same traps), so
//  the calls below need no guard.
inline void tsubuCheck(tsubu_result r, const char* what)
{
    if (r != TSUBU_RESULT_OK)
    {
        char detail[1024];
        tsubu_last_error(detail, sizeof detail);
        FatalErrorInFunction
            << "tsubu: " << what << ": " << tsubu_result_message(r) << nl
            << "    " << detail << exit(FatalError);
    }
}

inline tsubu_vec3 toTsubu(const vector& v)
{
    tsubu_vec3 t = {v.x(), v.y(), v.z()};
    return t;
}

inline vector fromTsubu(const tsubu_vec3& t)
{
    return vector(t.x, t.y, t.z);
}

uint32_t dragLawFromName(const word& name)
{
    if (name == "none") return TSUBU_DRAG_LAW_NONE;
    if (name == "SchillerNaumann") return TSUBU_DRAG_LAW_SCHILLER_NAUMANN;
    if (name == "DiFelice") return TSUBU_DRAG_LAW_DI_FELICE;
    if (name == "Gidaspow") return TSUBU_DRAG_LAW_GIDASPOW;
    if (name == "KochHill") return TSUBU_DRAG_LAW_KOCH_HILL;
    if (name == "Beetstra") return TSUBU_DRAG_LAW_BEETSTRA;
    FatalErrorInFunction
        << "unknown drag law '" << name << "' in constant/tsubuProperties; valid: none "
        << "SchillerNaumann DiFelice Gidaspow KochHill Beetstra" << exit(FatalError);
    return 0;
}


class tsubuCoupling
{
    const fvMesh& mesh_;
    tsubu_world* world_;
    tsubu_exchange* exchange_;
    double demDt_;
    vector gravity_;
    double rho_;

    // Per particle (storage order of the last locate()).
    std::vector<int32_t> cell_;
    std::vector<tsubu_vec3> uAt_, gradPAt_;
    std::vector<double> epsAt_;
    // Per cell of this rank.
    std::vector<double> vol_, eps_, ksl_;
    std::vector<tsubu_vec3> fExp_;
    label nClamped_;

public:

    tsubuCoupling(const fvMesh& mesh, const dictionary& dict, double rho, double mu)
    :
        mesh_(mesh),
        world_(nullptr),
        exchange_(nullptr),
        demDt_(0),
        rho_(rho),
        nClamped_(0)
    {
        fileName scene(dict.get<fileName>("scene"));
        if (!scene.isAbsolute())
        {
            scene = mesh.time().globalPath()/scene;
        }
        scene.expand();
        Info<< "tsubu " << tsubu_version() << ": world from " << scene << endl;
        tsubuCheck
        (
            tsubu_world_from_scene_file(scene.c_str(), nullptr, &world_),
            "tsubu_world_from_scene_file"
        );
        tsubu_world_config cfg;
        tsubuCheck(tsubu_world_get_config(world_, &cfg), "tsubu_world_get_config");
        demDt_ = cfg.dt;
        gravity_ = fromTsubu(cfg.gravity);

        tsubu_exchange_config xc;
        tsubuCheck(tsubu_exchange_config_init(&xc), "tsubu_exchange_config_init");
        xc.drag = dragLawFromName(dict.get<word>("drag"));
        // The fluid solves for the modified pressure p' = p - rho g.x (no hydrostatic
        // part): the particles get -V grad p' plus buoyancy -rho V g.
        xc.pressure_gradient = 1;
        xc.buoyancy = 1;
        xc.fluid_density = rho;
        xc.fluid_viscosity = mu;
        xc.eps_min = dict.getOrDefault<scalar>("epsMin", 0.1);
        xc.error_below_min = 0;
        tsubuCheck(tsubu_exchange_new(world_, &xc, &exchange_), "tsubu_exchange_new");

        const label nCells = mesh.nCells();
        vol_.resize(nCells);
        forAll(mesh.V(), c) vol_[c] = mesh.V()[c];
        eps_.assign(nCells, 1.0);
        ksl_.assign(nCells, 0.0);
        tsubu_vec3 zero = {0, 0, 0};
        fExp_.assign(nCells, zero);
        Info<< "tsubu: " << nParticles() << " particles, DEM dt " << demDt_
            << " s, gravity " << gravity_ << endl;
    }

    ~tsubuCoupling()
    {
        tsubu_exchange_free(exchange_);
        tsubu_world_free(world_);
    }

    tsubuCoupling(const tsubuCoupling&) = delete;
    void operator=(const tsubuCoupling&) = delete;

    double demDt() const { return demDt_; }
    const vector& gravity() const { return gravity_; }
    label nClamped() const { return nClamped_; }

    size_t nParticles() const
    {
        size_t n = 0;
        tsubuCheck(tsubu_world_particle_count(world_, &n), "tsubu_world_particle_count");
        return n;
    }

    //- DEM steps without fluid forces (external loads zero): settling before the coupling.
    void stepDry(uint64_t steps)
    {
        const size_t n = nParticles();
        std::vector<tsubu_vec3> f(n, tsubu_vec3{0, 0, 0});
        tsubuCheck
        (
            tsubu_world_set_external_loads(world_, f.data(), nullptr, n),
            "tsubu_world_set_external_loads"
        );
        tsubuCheck(tsubu_world_step(world_, steps), "tsubu_world_step");
    }

    void step(uint64_t steps)
    {
        tsubuCheck(tsubu_world_step(world_, steps), "tsubu_world_step");
    }

    //- Each particle's cell on this rank (-1: elsewhere; a particle found by several ranks
    //  belongs to the lowest), then the void fraction of this rank's cells.
    void locate(volScalarField& eps)
    {
        tsubu_vec3_view x;
        tsubuCheck(tsubu_world_positions(world_, &x), "tsubu_world_positions");
        const size_t n = x.len;
        cell_.assign(n, -1);
        labelList owner(n, Pstream::nProcs());
        for (size_t i = 0; i < n; ++i)
        {
            const label c = mesh_.findCell(point(x.ptr[i].x, x.ptr[i].y, x.ptr[i].z));
            if (c >= 0)
            {
                cell_[i] = c;
                owner[i] = Pstream::myProcNo();
            }
        }
        if (Pstream::parRun())
        {
            Pstream::listCombineGather(owner, minEqOp<label>());
            Pstream::listCombineScatter(owner);
            for (size_t i = 0; i < n; ++i)
            {
                if (owner[i] != Pstream::myProcNo()) cell_[i] = -1;
            }
        }
        uint32_t clamped = 0;
        tsubuCheck
        (
            tsubu_exchange_void_fraction
            (
                world_, exchange_, cell_.data(), n, vol_.data(), vol_.size(),
                eps_.data(), &clamped
            ),
            "tsubu_exchange_void_fraction"
        );
        nClamped_ = label(clamped);
        reduce(nClamped_, sumOp<label>());
        forAll(eps, c) eps[c] = eps_[c];
        eps.correctBoundaryConditions();
    }

    //- Fluid at the particles (cell values), forces on the particles, cell sources
    //  (implicit Ksl and explicit fExp, per unit volume) for the fluid. p is the kinematic
    //  modified pressure (m^2/s^2).
    void exchange
    (
        const volVectorField& U,
        const volScalarField& eps,
        const volVectorField& gradP,
        volScalarField& Ksl,
        volVectorField& fExp
    )
    {
        const size_t n = cell_.size();
        List<vector> u(n, Zero), g(n, Zero);
        scalarList e(n, 0.0);
        labelList found(n, 0);
        for (size_t i = 0; i < n; ++i)
        {
            const label c = cell_[i];
            if (c >= 0)
            {
                u[i] = U[c];
                g[i] = rho_*gradP[c];
                e[i] = eps[c];
                found[i] = 1;
            }
        }
        if (Pstream::parRun())
        {
            Pstream::listCombineGather(u, plusEqOp<vector>());
            Pstream::listCombineScatter(u);
            Pstream::listCombineGather(g, plusEqOp<vector>());
            Pstream::listCombineScatter(g);
            Pstream::listCombineGather(e, plusEqOp<scalar>());
            Pstream::listCombineScatter(e);
            Pstream::listCombineGather(found, plusEqOp<label>());
            Pstream::listCombineScatter(found);
        }
        uAt_.resize(n);
        gradPAt_.resize(n);
        epsAt_.resize(n);
        for (size_t i = 0; i < n; ++i)
        {
            uAt_[i] = toTsubu(u[i]);
            gradPAt_[i] = toTsubu(g[i]);
            // Outside the fluid (no rank found it): still fluid, no pressure gradient.
            epsAt_[i] = found[i] ? e[i] : 1.0;
        }
        tsubuCheck
        (
            tsubu_exchange_apply_forces
            (
                world_, exchange_, uAt_.data(), epsAt_.data(), gradPAt_.data(), n
            ),
            "tsubu_exchange_apply_forces"
        );
        tsubuCheck
        (
            tsubu_exchange_cell_sources
            (
                world_, exchange_, cell_.data(), n, vol_.data(), vol_.size(),
                ksl_.data(), fExp_.data()
            ),
            "tsubu_exchange_cell_sources"
        );
        forAll(Ksl, c)
        {
            Ksl[c] = ksl_[c];
            fExp[c] = fromTsubu(fExp_[c]);
        }
        Ksl.correctBoundaryConditions();
        fExp.correctBoundaryConditions();
    }

    //- Mean particle velocity and the lowest/highest particle centre.
    void stats(vector& vMean, vector& xMin, vector& xMax) const
    {
        tsubu_vec3_view x, v;
        tsubuCheck(tsubu_world_positions(world_, &x), "tsubu_world_positions");
        tsubuCheck(tsubu_world_velocities(world_, &v), "tsubu_world_velocities");
        vMean = Zero;
        xMin = vector(GREAT, GREAT, GREAT);
        xMax = -xMin;
        for (size_t i = 0; i < x.len; ++i)
        {
            const vector xi = fromTsubu(x.ptr[i]);
            vMean += fromTsubu(v.ptr[i]);
            xMin = min(xMin, xi);
            xMax = max(xMax, xi);
        }
        if (x.len > 0) vMean /= scalar(x.len);
    }

    //- Legacy VTK (ASCII POLYDATA) of the particles: one vertex per particle with radius,
    //  velocity, id; field data TimeValue (s, as foamToVTK writes). Written by the master only.
    void writeVtk(const fileName& path, double time) const
    {
        if (!Pstream::master()) return;
        tsubu_vec3_view x, v;
        tsubu_f64_view r;
        tsubu_u32_view id;
        tsubuCheck(tsubu_world_positions(world_, &x), "tsubu_world_positions");
        tsubuCheck(tsubu_world_velocities(world_, &v), "tsubu_world_velocities");
        tsubuCheck(tsubu_world_radii(world_, &r), "tsubu_world_radii");
        tsubuCheck(tsubu_world_ids(world_, &id), "tsubu_world_ids");
        const size_t n = x.len;
        FILE* f = std::fopen(path.c_str(), "w");
        if (!f)
        {
            FatalErrorInFunction << "cannot write " << path << exit(FatalError);
        }
        std::fprintf(f, "# vtk DataFile Version 3.0\ntsubu particles (tsubuFoam)\nASCII\n");
        std::fprintf(f, "DATASET POLYDATA\nFIELD FieldData 1\nTimeValue 1 1 double\n%.17g\n", time);
        std::fprintf(f, "POINTS %zu double\n", n);
        for (size_t i = 0; i < n; ++i)
        {
            std::fprintf(f, "%.17g %.17g %.17g\n", x.ptr[i].x, x.ptr[i].y, x.ptr[i].z);
        }
        std::fprintf(f, "VERTICES %zu %zu\n", n, 2*n);
        for (size_t i = 0; i < n; ++i) std::fprintf(f, "1 %zu\n", i);
        std::fprintf(f, "POINT_DATA %zu\nSCALARS radius double 1\nLOOKUP_TABLE default\n", n);
        for (size_t i = 0; i < n; ++i) std::fprintf(f, "%.17g\n", r.ptr[i]);
        std::fprintf(f, "VECTORS velocity double\n");
        for (size_t i = 0; i < n; ++i)
        {
            std::fprintf(f, "%.17g %.17g %.17g\n", v.ptr[i].x, v.ptr[i].y, v.ptr[i].z);
        }
        std::fprintf(f, "SCALARS id unsigned_int 1\nLOOKUP_TABLE default\n");
        for (size_t i = 0; i < n; ++i) std::fprintf(f, "%u\n", id.ptr[i]);
        std::fclose(f);
    }
};

} // End namespace Foam

#endif
