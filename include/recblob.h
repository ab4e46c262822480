/*
 * recblob.h - one hit's raw record as one compact, lossless blob (libFLAC).
 *
 * A record is [nch][n] floats in physical units, as the pipeline analysed
 * it. Each channel whose values are the device's counts through a known
 * conversion (recblob_conv: the drivers' own arithmetic) is stored as those
 * counts, 24-bit, in a mono FLAC stream; any other channel (a float file, a
 * record migrated from float32 rows) as its float32 values. Decoding gives
 * the very floats encoded, bit for bit: a channel is stored as counts only
 * when every value converts back to itself exactly.
 *
 * Layout, little-endian: "IMR1", u16 channels, u16 0, u32 frames, then per
 * channel a 36-byte entry { u8 kind (0 float32, 1 FLAC counts), u8[3] 0,
 * u32 bytes, f64 offset, f64 vpc, f64 range, f32 gain }, then the channels'
 * payloads back to back (docs/schema.md).
 *
 * It does not store anything (store.h) or know the drivers (drv.h): the
 * caller hands over the conversion. Invariant: recblob_decode(encode(x))
 * == x bitwise. Threads: one thread per handle; handles are independent.
 * libFLAC allocates inside an encode or a decode: keep them off a
 * real-time thread.
 */
#ifndef IMPACTD_RECBLOB_H
#define IMPACTD_RECBLOB_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define RECBLOB_MAX_CHANNELS 16		/* = CFG_MAX_CHANNELS */
#define RECBLOB_HEADER 12		/* bytes before the channel entries */
#define RECBLOB_ENTRY 36		/* bytes of one channel's entry */

struct recblob;

/*
 * How a count becomes a value: x = (float)(((double)count + offset) * vpc
 * / range) * gain, with a float multiply at the end (drv.h). valid false:
 * the channel has no counts.
 */
struct recblob_conv {
	bool valid;
	double offset, vpc, range;
	float gain;
};

/* What a blob holds, from its header alone. */
struct recblob_info {
	size_t nch, frames;
	int counts;			/* channels stored as FLAC counts */
};

/*
 * For records of nch (1..16) channels of n frames; rate [Hz] goes into the
 * FLAC headers only. Returns 0 or -ENOMEM / -EINVAL.
 */
int recblob_create(struct recblob **out, size_t nch, size_t n, double rate);
/* NULL is a no-op. */
void recblob_destroy(struct recblob *rb);

/* The largest blob recblob_encode writes for these records [bytes]. */
size_t recblob_max_bytes(const struct recblob *rb);

/*
 * Encode rec [nch][n] (borrowed) with conv [nch] (NULL: no channel has
 * counts) into out [size: cap >= recblob_max_bytes]. Returns the blob's
 * length in bytes, or -ENOSPC / -EIO (libFLAC failed; logged).
 */
long recblob_encode(struct recblob *rb, const float *rec, const struct recblob_conv *conv,
		    uint8_t *out, size_t cap);

/*
 * Decode blob [len] into rec [nch][n] of this handle's shape. Returns 0,
 * or -EPROTO for a blob that is not one, or of another shape (not logged:
 * the caller names the record).
 */
int recblob_decode(struct recblob *rb, const void *blob, size_t len, float *rec);

/* Read a blob's header. 0 or -EPROTO. Any thread. */
int recblob_info(const void *blob, size_t len, struct recblob_info *info);

/*
 * A blob of float32 channels from the values as they are: ch[i] [n]
 * floats (borrowed, may be unaligned), into out [size: RECBLOB_HEADER +
 * nch * (RECBLOB_ENTRY + 4 n)]. For migrating float32 records. Returns
 * the length. Any thread.
 */
size_t recblob_pack_floats(const void *const *ch, size_t nch, size_t n, uint8_t *out);

#endif
