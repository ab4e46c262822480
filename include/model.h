/*
 * model.h - the wheel model as text: its predictions, receptance curves and
 * parameter sweeps, and a stored run compared with the predictions stored
 * with it.
 *
 * It formats what wheel.c computes and what store.c holds, as aligned
 * tables, JSON or CSV. It computes no model itself and never writes the
 * store.
 *
 * Invariant: a comparison uses the predictions and the configuration stored
 * with the run, never today's defaults, so it reads the same years later.
 */
#ifndef IMPACTD_MODEL_H
#define IMPACTD_MODEL_H

#include <stdint.h>
#include <stdio.h>

#include "report.h"

struct store;
struct wheel_params;

/* Natural frequencies and the parameters they come from. Returns 0. */
int model_print_modes(const struct wheel_params *p, enum report_fmt fmt, FILE *out);

/*
 * Receptance along [flo, fhi] Hz in steps of df Hz at angle theta [rad]:
 * radial (with the hub, and the tread alone) or axial. Returns 0 or -EINVAL.
 */
int model_print_receptance(const struct wheel_params *p, int axial, double theta, double flo,
			   double fhi, double df, enum report_fmt fmt, FILE *out);

/*
 * Natural frequencies while the parameter named key goes from lo to hi in
 * steps of step. Returns 0, -ENOENT for an unknown key (logged) or -EINVAL.
 */
int model_print_sweep(const struct wheel_params *p, const char *key, double lo, double hi,
		      double step, enum report_fmt fmt, FILE *out);

/*
 * Each predicted mode of run matched to a measured peak on the channel of
 * its direction (radial, axial) within tol (relative, e.g. 0.05), the peaks
 * no prediction explains, and, with a hammer, the measured receptance
 * against the model's in octave bands. Returns 0, -ENOENT (no such run,
 * logged), or <0.
 */
int model_compare(struct store *st, int64_t run, double tol, enum report_fmt fmt, FILE *out);

#endif
