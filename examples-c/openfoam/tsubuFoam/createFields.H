// Fluid properties and coupling settings: constant/tsubuProperties.
IOdictionary tsubuProperties
(
    IOobject
    (
        "tsubuProperties",
        runTime.constant(),
        mesh,
        IOobject::MUST_READ,
        IOobject::NO_WRITE
    )
);
const scalar rhoValue(tsubuProperties.get<scalar>("rho"));   // kg/m^3
const scalar muValue(tsubuProperties.get<scalar>("mu"));     // Pa s
const dimensionedScalar rho("rho", dimDensity, rhoValue);
const dimensionedScalar nu("nu", dimViscosity, muValue/rhoValue);
const label settleSteps(tsubuProperties.getOrDefault<label>("settleSteps", 0));

Info<< "Reading field U (interstitial fluid velocity)\n" << endl;
volVectorField U
(
    IOobject("U", runTime.timeName(), mesh, IOobject::MUST_READ, IOobject::AUTO_WRITE),
    mesh
);

Info<< "Reading field p (kinematic modified pressure (p - rho g.x)/rho)\n" << endl;
volScalarField p
(
    IOobject("p", runTime.timeName(), mesh, IOobject::MUST_READ, IOobject::AUTO_WRITE),
    mesh
);

Info<< "Reading field eps (fluid void fraction)\n" << endl;
volScalarField eps
(
    IOobject("eps", runTime.timeName(), mesh, IOobject::MUST_READ, IOobject::AUTO_WRITE),
    mesh
);

Info<< "Reading/calculating face flux field phi\n" << endl;
surfaceScalarField phi
(
    IOobject("phi", runTime.timeName(), mesh, IOobject::READ_IF_PRESENT, IOobject::AUTO_WRITE),
    fvc::flux(U)
);

// Implicit drag coefficient K_sl = sum beta_p / V_c (kg m^-3 s^-1) and explicit drag
// f_exp = sum beta_p v_p / V_c (N m^-3) of the particles on the fluid: the force per unit
// volume is f_exp - K_sl U (both extrapolated to the boundaries).
volScalarField Ksl
(
    IOobject("Ksl", runTime.timeName(), mesh, IOobject::NO_READ, IOobject::AUTO_WRITE),
    mesh,
    dimensionedScalar(dimDensity/dimTime, Zero),
    zeroGradientFvPatchScalarField::typeName
);
volVectorField fExp
(
    IOobject("fExp", runTime.timeName(), mesh, IOobject::NO_READ, IOobject::AUTO_WRITE),
    mesh,
    dimensionedVector(dimForce/dimVolume, Zero),
    zeroGradientFvPatchVectorField::typeName
);
volVectorField gradP
(
    IOobject("gradP", runTime.timeName(), mesh, IOobject::NO_READ, IOobject::NO_WRITE),
    fvc::grad(p)
);

label pRefCell = 0;
scalar pRefValue = 0.0;
setRefCell(p, pimple.dict(), pRefCell, pRefValue);
mesh.setFluxRequired(p.name());

tsubuCoupling particles(mesh, tsubuProperties, rhoValue, muValue);

surfaceScalarField epsf("epsf", fvc::interpolate(eps));
surfaceScalarField epsPhi("epsPhi", epsf*phi);
