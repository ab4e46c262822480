/*
 * keep.h - a run's raw hit records, compressed on a thread of their own,
 * until the run is written.
 *
 * keep_put copies one record [nch][block] into a free slot of KEEP_SLOTS
 * and returns; the keeper thread encodes it (recblob.h, the source's
 * counts in FLAC) and appends the blob to an unnamed temporary file, once.
 * So the thread that analyses the stream never compresses, and writes
 * nothing but a memcpy; it waits only when every slot is still waiting
 * (a replay outrunning the encoder). After keep_flush, keep_get gives a
 * record's blob back as it will be stored, and keep_decode its floats.
 * It does not judge or store anything (run_save.h does).
 *
 * Invariant: record i is the i-th kept, and keep_decode(i) gives back its
 * floats bit for bit. Nothing is allocated by keep_put.
 *
 * Threads: one thread (the run's processing thread) calls every function;
 * the keeper thread is internal, started by keep_create and joined by
 * keep_destroy.
 */
#ifndef IMPACTD_KEEP_H
#define IMPACTD_KEEP_H

#include <stddef.h>
#include <stdint.h>

#define KEEP_SLOTS 4			/* records waiting for the keeper at most */

struct keep;
struct recblob_conv;

/*
 * For records of nch channels of block frames at rate [Hz]; conv [nch]
 * (copied; NULL: the source has no counts) says how the source's counts
 * became the values. Returns 0 or a negative errno (logged).
 */
int keep_create(struct keep **out, size_t nch, size_t block, double rate,
		const struct recblob_conv *conv);
/* Stop the keeper and free everything; NULL is a no-op. */
void keep_destroy(struct keep *k);

/*
 * Keep record rec [nch * block] (copied). Returns its index (0, 1, ...),
 * or the keeper's first error (-EIO, -ENOSPC: logged) once it has one.
 */
long keep_put(struct keep *k, const float *rec);
/* Keep an encoded record, blob [len] (copied), as it is: keep_put's return. */
long keep_put_blob(struct keep *k, const void *blob, size_t len);

/* Wait until every record is in the file. 0 or the keeper's first error. */
int keep_flush(struct keep *k);
/*
 * After keep_flush: record idx's blob (borrowed until the next keep_get
 * or keep_decode) and its length. 0, -ENOENT or -EIO (logged).
 */
int keep_get(struct keep *k, long idx, const void **blob, size_t *len);
/* After keep_flush: record idx's floats into rec [nch * block]. 0 or -EIO (logged). */
int keep_decode(struct keep *k, long idx, float *rec);

/* Records kept, and the bytes of their blobs. */
long keep_get_count(const struct keep *k);
uint64_t keep_get_bytes(struct keep *k);

#endif
