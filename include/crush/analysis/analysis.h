// Analysis module: the measurements of the paper's results sections, computed from what a run
// leaves behind (the fragment record of crush::fracture and the solved contacts of a step).
//
// What it computes, and where in Iliev, Wittel & Herrmann the quantity is defined:
//  - particle size distributions of x = d / d_max (sec. 3.1 single grain, sec. 3.2 packed bed):
//    the cumulative volume fraction CVF(x) and number / volume densities on logarithmic bins,
//    for the fragment population at a chosen moment (step, plate displacement or plate load);
//  - fits (fits.h): log-normal by maximum likelihood on ln x and by least squares of the CDF to
//    a CVF (single grain); the power-law tail alpha of the density above x = 0.2 by maximum
//    likelihood (Clauset, Shalizi & Newman 2009) or by a log-log slope (packed bed, alpha ~ 2.45);
//    the data-collapse exponent gamma of CVF(x h^-gamma) (gamma ~ 0.7); exponential fits
//    <z> = A exp(c x) of the coordination number (c ~ 1.0 .. 2.1);
//  - contact statistics (contact_statistics.h): the normalised mean normal force by zenith angle
//    <f_n>*(phi) (eqs. force_orient, force_orient_norm) for all grain pairs (N1) and for pairs of
//    grains of generation < 4 (N2); the coordination number per grain and its mean against
//    d / d_max; the edges of the force network;
//  - averages over realizations (averages.h): pointwise mean and standard deviation of curves on
//    a common grid, and the resampling of a CVF onto such a grid (linear in ln x);
//  - the one recipe from a snapshot's fragments to the reported PSD and fits, with the fragment
//    counts that say whether a fit means anything (psd_recipe.h).
//  - the one recipe for the data collapse over heights and realizations: gamma pooled and per
//    realization, on the sizes themselves (collapse_recipe.h).
//
// Everything is a pure function of plain data (spans of doubles, size samples, contact records);
// thin adapters read a dynamics::World or a fracture::Fracture. Nothing here modifies the world
// or the fragment record. Bad input (empty samples, non-positive sizes, a threshold above all
// data, mismatched lengths) is an Error whose message names the argument, never a crash.
//
// Invariants: a CVF is non-decreasing and ends at exactly 1; binned densities integrate to 1 over
// their bins; a population rebuilt from the fragment record conserves the initial volume (split
// parents are replaced by their children, fragments that left the simulation stay in it).
#pragma once

#include "crush/analysis/averages.h"
#include "crush/analysis/collapse_recipe.h"
#include "crush/analysis/contact_statistics.h"
#include "crush/analysis/fits.h"
#include "crush/analysis/psd.h"
#include "crush/analysis/network_recipe.h"
#include "crush/analysis/psd_recipe.h"
