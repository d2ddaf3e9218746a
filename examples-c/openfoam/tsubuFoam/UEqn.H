// Model A momentum (kinematic, divided by rho_f), conservative form with the continuity
// residual removed:
//   ddt(eps U) + div(eps phi U) - U (ddt(eps) + div(eps phi)) - div(eps nu_eff grad U)
//     + (K_sl/rho) U  =  f_exp/rho - eps grad(p)
// with p the kinematic modified pressure (gravity is in p: p' = p - rho g.x).
volScalarField epsNu("epsNu", eps*nu);

fvVectorMatrix UEqn
(
    fvm::ddt(eps, U) + fvm::div(epsPhi, U)
  - fvm::Sp(fvc::ddt(eps) + fvc::div(epsPhi), U)
  - fvm::laplacian(epsNu, U)
  - fvc::div(epsNu*dev2(T(fvc::grad(U))))
  + fvm::Sp(Ksl/rho, U)
);

UEqn.relax();

volScalarField rAU("rAU", 1.0/UEqn.A());
surfaceScalarField rAUf("rAUf", fvc::interpolate(rAU));

// The explicit drag as a face flux (as the pressure gradient: no cell-centre body force in
// the flux interpolation).
surfaceScalarField phiForces("phiForces", fvc::flux(rAU*fExp/rho));

// On a boundary with fixedFluxPressure (inlet, walls) the drag of the adjacent cell,
// implicit part included, sets the pressure gradient there (the boundary flux stays the
// prescribed one): snGrad p = n.(f_exp - K_sl U_c)/(rho eps_c). Elsewhere no body-force flux.
forAll(phiForces.boundaryField(), patchi)
{
    fvsPatchScalarField& pf = phiForces.boundaryFieldRef()[patchi];
    if (pf.coupled())
    {
        continue;
    }
    if (isA<fixedFluxPressureFvPatchScalarField>(p.boundaryField()[patchi]))
    {
        const vectorField Uc(U.boundaryField()[patchi].patchInternalField());
        const scalarField ec(eps.boundaryField()[patchi].patchInternalField());
        const vectorField fc(fExp.boundaryField()[patchi].patchInternalField());
        const scalarField Kc(Ksl.boundaryField()[patchi].patchInternalField());
        pf =
            epsf.boundaryField()[patchi]*rAU.boundaryField()[patchi]
           *(((fc - Kc*Uc)/(rhoValue*ec)) & mesh.Sf().boundaryField()[patchi]);
    }
    else
    {
        pf = 0.0;
    }
}

if (pimple.momentumPredictor())
{
    solve
    (
        UEqn
     ==
        fvc::reconstruct
        (
            phiForces/rAUf - epsf*fvc::snGrad(p)*mesh.magSf()
        )
    );
}
