/*
 * vec.h - growing an array by doubling, the one way the program does it.
 *
 * For lists whose length is known only at the end (hits, gaps, stored
 * runs, spectra): the caller keeps the pointer, the count and the
 * capacity; vec_grow makes room for one more. Any thread, on its own
 * array.
 */
#ifndef IMPACTD_VEC_H
#define IMPACTD_VEC_H

#include <stddef.h>

/*
 * Make room for element n of the array *items (a pointer to the caller's
 * T * pointer) of *cap elements of size bytes: when n == *cap it doubles
 * (first: the capacity of an empty array). Returns 0, or -ENOMEM with the
 * array untouched.
 */
int vec_grow(void *items, size_t *cap, size_t n, size_t size, size_t first);

/*
 * The same for ncols parallel arrays of doubles (*cols[i], the columns of
 * one table) that share *cap: all grow together. 0 or -ENOMEM (then
 * *cap is unchanged; a column may have grown, which is harmless).
 */
int vec_grow_columns(double **const cols[], size_t ncols, size_t *cap, size_t n, size_t first);

#endif
