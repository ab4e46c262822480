/*
 * mod.h - the parts of impactd loaded only when they are used: the live
 * driver (libiio, and libxml2 and ICU behind it) and the web page's server
 * (libmicrohttpd, and GnuTLS behind it).
 *
 * A replay or a query never maps those libraries: together with what they
 * pull in they are about 5 MiB of every process's resident memory before
 * it has done anything (see README Performance). Each part is a shared
 * object, NAME.so, in lib/impactd beside the executables' directory
 * (PREFIX/lib/impactd for PREFIX/bin or PREFIX/sbin; BUILD/lib/impactd
 * for BUILD/impactd and BUILD/tests/test_x), exporting one const table.
 * A part is loaded once, with every symbol bound at load, and stays
 * loaded for the life of the process.
 *
 * It does not know what the tables hold. Threads: any; loads are
 * serialised.
 */
#ifndef IMPACTD_MOD_H
#define IMPACTD_MOD_H

#include <stddef.h>

/*
 * The table `symbol` of part `name` ("iio", "web") into *out (borrowed,
 * valid for the life of the process). 0, or -ELIBACC when the part is not
 * installed or cannot be loaded (logged once per call: the paths tried and
 * the loader's reason).
 */
int mod_get(const char *name, const char *symbol, const void **out);
/*
 * The running program's directory (from /proc/self/exe) into dir [size],
 * where its parts, its page and impactctl are found from. 0, or -ENOENT.
 */
int mod_exe_dir(char *dir, size_t size);

#endif
