/*
 * match.h - pairing predicted natural frequencies with measured peaks.
 *
 * Used to compare the wheel model with a run (and, later, two runs). Pure:
 * it pairs numbers and knows nothing of modes, channels or the store.
 *
 * Invariant: each prediction and each peak is used at most once; among all
 * pairs within the tolerance, the closest (in relative deviation) are
 * taken first, so a result never depends on the order of the inputs.
 */
#ifndef IMPACTD_MATCH_H
#define IMPACTD_MATCH_H

#include <stddef.h>

/*
 * Pair predicted frequencies pred [size: np] with measured ones meas
 * [size: nm] (Hz, any order) whose relative deviation |meas - pred| / pred
 * is at most tol (e.g. 0.05). out_pred [size: np] receives, for each
 * prediction, the index of its peak or -1; out_meas [size: nm] the index of
 * its prediction or -1. Returns the number of pairs, or -EINVAL (tol < 0,
 * or more than MATCH_MAX of either).
 */
#define MATCH_MAX 1024
int match_nearest(const double *pred, size_t np, const double *meas, size_t nm, double tol,
		  int *out_pred, int *out_meas);

#endif
