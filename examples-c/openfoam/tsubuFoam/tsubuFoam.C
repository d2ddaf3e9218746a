/*---------------------------------------------------------------------------*\
Application
    tsubuFoam

Description
    Unresolved CFD-DEM: the volume-averaged incompressible Navier-Stokes equations of the
    fluid (model A: eps rho (dU/dt + div(U U)) = -eps grad p + div(eps tau) + R_pf
    + eps rho g, continuity d(eps)/dt + div(eps U) = 0) in OpenFOAM, with tsubu
    (include/tsubu.h, the C ABI of the tsubu DEM engine) as the particle phase.

    Every fluid time step:
      1. each particle's cell (fvMesh::findCell of its centre) and the cell volumes go to
         tsubu, which returns the void fraction eps per cell (centre method);
      2. the fluid velocity, void fraction and gradient of the modified pressure of the
         particle's cell (cell values, no interpolation) go to tsubu, which sets drag,
         pressure-gradient force and buoyancy on each particle and returns the momentum
         source of the fluid per cell: implicit K_sl (fvm::Sp) and explicit f_exp;
      3. tsubu steps the DEM deltaT/dt_DEM times;
      4. PIMPLE/PISO solves the fluid with eps, K_sl and f_exp.

    Settings: constant/tsubuProperties (scene, rho, mu, drag, epsMin, settleSteps).
    Outputs: the fields U, p, eps, Ksl, fExp, phi at the write times; per write time the
    particles as legacy VTK in particlesVTK/ (with particles.vtk.series for ParaView), and a
    line per fluid step in postProcessing/tsubu/particles.dat.

    Written for tsubu from the OpenFOAM API (pisoFoam/DPMFoam were read for API usage);
    not derived from CFDEMcoupling or LIGGGHTS.
\*---------------------------------------------------------------------------*/

#include "fvCFD.H"
#include "pimpleControl.H"
#include "fixedValueFvPatchFields.H"
#include "zeroGradientFvPatchFields.H"
#include "fixedFluxPressureFvPatchScalarField.H"
#include "OSspecific.H"
#include "tsubuCoupling.H"

int main(int argc, char *argv[])
{
    argList::addNote
    (
        "Unresolved CFD-DEM: volume-averaged incompressible fluid (model A) with tsubu"
        " as the particle phase."
    );

    #include "setRootCaseLists.H"
    #include "createTime.H"
    #include "createMesh.H"
    #include "createControl.H"
    #include "createFields.H"

    // DEM steps per fluid step.
    const scalar demDt = particles.demDt();
    const scalar ratio = runTime.deltaTValue()/demDt;
    const label nSub = label(std::floor(ratio + 0.5));
    if (nSub < 1 || mag(nSub*demDt - runTime.deltaTValue()) > 1e-9*runTime.deltaTValue())
    {
        FatalErrorInFunction
            << "the fluid deltaT " << runTime.deltaTValue() << " s (system/controlDict) must"
            << " be a whole number of DEM steps (tsubu dt " << demDt << " s)"
            << exit(FatalError);
    }
    Info<< "tsubu: " << nSub << " DEM steps per fluid step" << endl;

    if (settleSteps > 0)
    {
        Info<< "tsubu: " << settleSteps << " DEM steps without fluid (settling)" << endl;
        particles.stepDry(uint64_t(settleSteps));
    }

    // Output: particle VTK per write time, a time series of the particle phase.
    const fileName caseDir(runTime.globalPath());
    const fileName vtkDir(caseDir/"particlesVTK");
    autoPtr<OFstream> log;
    DynamicList<scalar> vtkTimes;
    DynamicList<label> vtkIndices;
    if (Pstream::master())
    {
        mkDir(vtkDir);
        mkDir(caseDir/"postProcessing"/"tsubu");
        log.reset(new OFstream(caseDir/"postProcessing"/"tsubu"/"particles.dat"));
        log().precision(10);
        log()
            << "# time n_particles v_mean_x v_mean_y v_mean_z x_min_z x_max_z"
            << " n_clamped_cells" << nl;
    }
    auto writeParticles = [&]()
    {
        const label idx = runTime.timeIndex();
        particles.writeVtk
        (
            vtkDir/("particles_" + Foam::name(idx) + ".vtk"), runTime.value()
        );
        if (Pstream::master())
        {
            vtkTimes.append(runTime.value());
            vtkIndices.append(idx);
            OFstream series(vtkDir/"particles.vtk.series");
            series.precision(12);
            series << "{\n  \"file-series-version\" : \"1.0\",\n  \"files\" : [\n";
            forAll(vtkTimes, k)
            {
                series
                    << "    { \"name\" : \"particles_" << vtkIndices[k]
                    << ".vtk\", \"time\" : " << vtkTimes[k] << " }"
                    << (k + 1 < vtkTimes.size() ? ",\n" : "\n");
            }
            series << "  ]\n}\n";
        }
    };

    // Void fraction of the initial (settled) particles.
    particles.locate(eps);
    epsf = fvc::interpolate(eps);
    epsPhi = epsf*phi;
    writeParticles();

    Info<< "\nStarting time loop\n" << endl;

    while (runTime.run())
    {
        ++runTime;
        Info<< "Time = " << runTime.timeName() << nl << endl;

        // 1-2. Particles -> cells, void fraction, fluid at the particles, forces, sources.
        particles.locate(eps);
        epsf = fvc::interpolate(eps);
        epsPhi = epsf*phi;
        gradP = fvc::grad(p);
        particles.exchange(U, eps, gradP, Ksl, fExp);

        // 3. DEM.
        particles.step(uint64_t(nSub));

        // 4. Fluid.
        while (pimple.loop())
        {
            #include "UEqn.H"

            while (pimple.correct())
            {
                #include "pEqn.H"
            }
        }

        vector vMean, xMin, xMax;
        particles.stats(vMean, xMin, xMax);
        Info<< "tsubu: " << particles.nParticles() << " particles, mean velocity " << vMean
            << ", z " << xMin.z() << " .. " << xMax.z() << ", clamped cells "
            << particles.nClamped() << endl;
        if (Pstream::master())
        {
            log()
                << runTime.value() << ' ' << particles.nParticles() << ' '
                << vMean.x() << ' ' << vMean.y() << ' ' << vMean.z() << ' '
                << xMin.z() << ' ' << xMax.z() << ' ' << particles.nClamped() << nl;
            log().flush();
        }

        runTime.write();
        if (runTime.writeTime())
        {
            writeParticles();
        }

        runTime.printExecutionTime(Info);
    }

    Info<< "End\n" << endl;

    return 0;
}
