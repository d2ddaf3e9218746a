// Pressure correction for model A: U = HbyA + rAU (f_exp/rho - eps grad p), continuity
// ddt(eps) + div(eps_f phi) = 0  =>  laplacian(eps_f^2 rAU_f, p) = ddt(eps) + div(eps_f phiHbyA).
{
    volVectorField HbyA(constrainHbyA(rAU*UEqn.H(), U, p));

    surfaceScalarField phiHbyA
    (
        "phiHbyA",
        fvc::flux(HbyA) + epsf*rAUf*fvc::ddtCorr(U, phi)
    );

    if (p.needReference())
    {
        adjustPhi(phiHbyA, U, p);
    }

    phiHbyA += phiForces;

    surfaceScalarField epsRAUf("epsRAUf", epsf*rAUf);
    constrainPressure(p, U, phiHbyA, epsRAUf);

    while (pimple.correctNonOrthogonal())
    {
        fvScalarMatrix pEqn
        (
            fvm::laplacian(sqr(epsf)*rAUf, p)
         ==
            fvc::ddt(eps) + fvc::div(epsf*phiHbyA)
        );

        pEqn.setReference(pRefCell, pRefValue);

        pEqn.solve(mesh.solver(p.select(pimple.finalInnerIter())));

        if (pimple.finalNonOrthogonalIter())
        {
            phi = phiHbyA - pEqn.flux()/epsf;

            p.relax();

            U = HbyA + rAU*fvc::reconstruct((phiForces - pEqn.flux()/epsf)/rAUf);
            U.correctBoundaryConditions();
        }
    }
    epsPhi = epsf*phi;

    // Continuity error of the fluid volume, ddt(eps) + div(eps phi), volume-weighted.
    volScalarField contErr(fvc::ddt(eps) + fvc::div(epsPhi));
    const scalar sumLocalContErr =
        runTime.deltaTValue()*mag(contErr)().weightedAverage(mesh.V()).value();
    Info<< "fluid continuity error: sum local = " << sumLocalContErr << endl;
}
