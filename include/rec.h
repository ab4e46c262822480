/*
 * rec.h - the raw recording of a measurement session, and its metadata.
 *
 * A recording holds the counts a live driver delivered, exactly: a 24-bit
 * FLAC (libsndfile) with one column per configured channel, in the
 * configuration's order, and in its COMMENT the channel map and each
 * channel's conversion, one line per item:
 *
 *     impactd-recording 1
 *     channel NAME index=N kind=acceleration|force sensitivity=S vpc=V offset=O
 *
 * (volts = (count + O) * V, printed with 17 significant digits so they read
 * back exactly). Replaying the file with the same configuration gives the
 * frames of the session bit for bit, and so the same run. It does not
 * record the discontinuities of the stream: a gap is in the database
 * (table gaps), the file holds the delivered frames back to back. A
 * session's recording ends where the device came back with another
 * conversion (run_acq.h): one file has one conversion per channel.
 *
 * Invariant: nothing is allocated after rec_open; a recording that is not
 * finished by rec_close(.., true) is removed, never left half written.
 *
 * Threads: one thread at a time; a session opens and closes a recording
 * on its run's thread and writes it from the processing thread.
 */
#ifndef IMPACTD_REC_H
#define IMPACTD_REC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define REC_MAX_CHANNELS 16	/* = CFG_MAX_CHANNELS */
#define REC_MAX_FRAMES 4096	/* frames per rec_write at most */

struct cfg;
struct drv;
struct rec;

/* A recorded channel, as its metadata line says. */
struct rec_channel {
	char name[32];
	int index;		/* scan index on the device */
	bool force;		/* force (N) or acceleration (m/s^2) */
	double sensitivity;	/* mV/N or mV/g */
	double vpc;		/* volts per count */
	double offset;		/* counts added before scaling */
};

struct rec_info {
	size_t nch;
	struct rec_channel ch[REC_MAX_CHANNELS];
};

/*
 * Create the FLAC at path for the channels of c, with the conversion of d
 * (drv_get_scale: a driver without counts is -ENOTSUP) and title as its
 * TITLE (the wheel). Returns 0 or a negative errno (logged with the path).
 */
int rec_open(struct rec **out, const char *path, const struct cfg *c, const struct drv *d,
	     const char *title);
/*
 * Append n <= REC_MAX_FRAMES frames of counts [n * nch], interleaved, 24-bit
 * signed values (a count outside +-2^23 is clipped and logged once).
 * Returns 0 or a negative errno (logged; the recording is then broken and
 * rec_close reports it).
 */
int rec_write(struct rec *w, const int32_t *counts, size_t n);
/*
 * Finish (keep) or remove (!keep) the file and free w. NULL is a no-op.
 * Returns 0, or a negative errno when a kept recording is incomplete (the
 * file is then removed).
 */
int rec_close(struct rec *w, bool keep);
/* The path being written (borrowed, lives as long as w). */
const char *rec_get_path(const struct rec *w);
/* Frames written so far. */
uint64_t rec_get_frames(const struct rec *w);

/*
 * Parse a recording's COMMENT text (may be NULL). Returns 1 and fills out
 * for an impactd recording, 0 for any other text, or -EINVAL (logged with
 * path and the line) for a damaged impactd header.
 */
int rec_parse(const char *text, const char *path, struct rec_info *out);

#endif
