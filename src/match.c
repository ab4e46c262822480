/*
 * match.c - pairing predicted frequencies with measured peaks (see match.h).
 *
 * The candidate pairs are few (a tolerance of a few percent), so they are
 * collected and taken closest first: O(np nm) to find, O(k log k) to sort.
 */
#include "match.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>

struct cand {
	double dev;		/* relative deviation */
	int p, m;
};

static int by_dev(const void *a, const void *b)
{
	const struct cand *x = a, *y = b;

	if (x->dev != y->dev)
		return x->dev < y->dev ? -1 : 1;
	if (x->p != y->p)		/* ties: a fixed order */
		return x->p - y->p;
	return x->m - y->m;
}

int match_nearest(const double *pred, size_t np, const double *meas, size_t nm, double tol,
		  int *out_pred, int *out_meas)
{
	static _Thread_local struct cand c[MATCH_MAX * 8];
	size_t nc = 0;
	int pairs = 0;

	if (!(tol >= 0) || np > MATCH_MAX || nm > MATCH_MAX)
		return -EINVAL;
	for (size_t i = 0; i < np; i++)
		out_pred[i] = -1;
	for (size_t j = 0; j < nm; j++)
		out_meas[j] = -1;
	for (size_t i = 0; i < np; i++)
		for (size_t j = 0; j < nm; j++) {
			double dev = fabs(meas[j] - pred[i]) / pred[i];

			if (dev <= tol && nc < sizeof(c) / sizeof(c[0]))
				c[nc++] = (struct cand){ dev, (int)i, (int)j };
		}
	qsort(c, nc, sizeof(c[0]), by_dev);
	for (size_t k = 0; k < nc; k++)
		if (out_pred[c[k].p] < 0 && out_meas[c[k].m] < 0) {
			out_pred[c[k].p] = c[k].m;
			out_meas[c[k].m] = c[k].p;
			pairs++;
		}
	return pairs;
}
