/* An LD_PRELOAD library for the output-safety test: it kills the process with SIGKILL just
 * before its N-th write to a file, or its N-th rename, so that the test can check what a kill at
 * that point leaves behind. CG_KILL_AT="write:N" or "rename:N"; only a process named "cg" is
 * killed (gnuplot, started by cg, inherits the variable and is left alone). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <unistd.h>

static long count_writes, count_renames;

static void maybe_die(const char *what, long *counter) {
    const char *spec = getenv("CG_KILL_AT");
    if (!spec || strcmp(program_invocation_short_name, "cg") != 0) return;
    const size_t n = strlen(what);
    if (strncmp(spec, what, n) != 0 || spec[n] != ':') return;
    if (++*counter == atol(spec + n + 1)) raise(SIGKILL);
}

#define NEXT(name) ((__typeof__(&name))dlsym(RTLD_NEXT, #name))

ssize_t write(int fd, const void *buf, size_t count) {
    if (fd > 2) maybe_die("write", &count_writes);
    return NEXT(write)(fd, buf, count);
}

ssize_t writev(int fd, const struct iovec *iov, int iovcnt) {
    if (fd > 2) maybe_die("write", &count_writes);
    return NEXT(writev)(fd, iov, iovcnt);
}

ssize_t pwrite(int fd, const void *buf, size_t count, off_t offset) {
    if (fd > 2) maybe_die("write", &count_writes);
    return NEXT(pwrite)(fd, buf, count, offset);
}

ssize_t pwrite64(int fd, const void *buf, size_t count, off64_t offset) {
    if (fd > 2) maybe_die("write", &count_writes);
    return NEXT(pwrite64)(fd, buf, count, offset);
}

int rename(const char *from, const char *to) {
    maybe_die("rename", &count_renames);
    return NEXT(rename)(from, to);
}
