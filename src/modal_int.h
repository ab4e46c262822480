/*
 * modal_int.h - what the two files of the modal module share and nothing
 * else includes: modal.c (the estimator and its stabilisation) and
 * modal_lsfd.c (the model with its poles given). Both export only what
 * include/modal.h declares.
 */
#ifndef IMPACTD_MODAL_INT_H
#define IMPACTD_MODAL_INT_H

#include "modal.h"

#include <stdbool.h>

/* qsort's order for struct modal_pole: increasing frequency. */
int modal_int_by_frequency(const void *a, const void *b);
/*
 * Are p and q one mode? Within MODAL_SAME in frequency, or a tenth of the
 * half-power bandwidth (2 zeta f) of the more damped: a heavily damped
 * pole wanders more, and two modes that close could not be told apart.
 */
bool modal_int_same(const struct modal_pole *p, const struct modal_pole *q);

#endif
