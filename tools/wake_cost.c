// wake_cost: what waking a blocked process costs the process that wakes it, on this machine,
// once a millisecond (as the plant's real-time thread wakes an event-waiting controller), by
// the kernel mechanism used, beside a plain system call and a waiter that spins.
//
//     cc -O2 -o wake_cost tools/wake_cost.c && ./wake_cost [--ticks N] [--no-fifo] [--json]
//
// The CPUs used are those this process may run on (its affinity, as `taskset` or a cpuset set
// it). The waker runs on the last of them at SCHED_FIFO 80 (unless --no-fifo, or when the
// system refuses it: the header line says which). For each mechanism and each place of the
// waiter (on another allowed CPU, on the waker's CPU, or anywhere allowed), a child process at
// normal priority blocks on the mechanism. The waker sleeps to an absolute 1 ms deadline,
// stamps the time in shared memory, wakes the child, and stamps the time again.
//
// Printed, one markdown row each, p50 / p99 / max in microseconds:
//   - the waker's cost: the second stamp minus the first;
//   - the wake latency: the child's clock reading after its wait returned, minus the first
//     stamp of the oldest tick it had not yet answered (so a child that falls behind is timed
//     against the tick that is waiting longest, not against the newest);
//   - ticks answered: how many of the N ticks (default 3000) the child's wait returned for,
//     then in brackets how many times it returned. A futex or eventfd wait that returns once
//     for two ticks that came before it ran answers both; a datagram wait returns once per
//     datagram. After the last tick the waker waits up to 2 s for the child to answer every
//     tick. A mechanism that woke nobody shows 0 of N;
//   - the child's CPU time as a share of the row's time: a few percent for a child that
//     blocks, about 100 for one that spins.
// The tool exits 1 when a child fails or is lost. With --json it prints one JSON object
// instead: the header's facts (waker_cpu, cpus_allowed, priority, ticks) and `rows`, each with
// mechanism, waiter, waker_cost_us and wake_latency_us ({p50, p99, max}, or null), and
// ticks_answered, returns and child_cpu_pct (null without a child).
// Without SCHED_FIFO a child on the waker's CPU may preempt the waker inside its wake call, and
// the waker's cost then includes the child's run.
//
// Mechanisms:
//   spin        the child spins on the shared stamp: no system call, no wake-up (a polling peer)
//   futex       a shared futex word, the child in FUTEX_WAIT, the waker's FUTEX_WAKE
//   eventfd     the child in read(2) on an eventfd, the waker's write(2)
//   dgram       a unix datagram socket pair, the child in recv(2), the waker's send(2): the
//               kind of socket of iceoryx2's events on `ipc::Service`
//   dgram-poll  the same, the child blocked in poll(2) first
// Baselines, no child: `getrusage` (RUSAGE_THREAD, a cheap system call) and `futex-idle`
// (FUTEX_WAKE with nobody waiting).
//
// docs/performance.md ("Session 15: what a wake-up costs on this machine") has the figures of
// the 2-vCPU VM of issue 13 and what they mean for the plant path's goal.
#define _GNU_SOURCE
#include <errno.h>
#include <linux/futex.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define MAX_TICKS 1000000

enum mech { SPIN, FUTEX, EVENTFD, DGRAM, DGRAM_POLL, GETRUSAGE, FUTEX_IDLE };
static const char *const MECH_NAMES[] = {"spin",       "futex",     "eventfd",   "dgram",
                                         "dgram-poll", "getrusage", "futex-idle"};

// The waker writes stamp_ns[i] and then sets seq to i + 1; the child answers ticks in order,
// and writes each latency before it counts the return in `seen`.
struct shared {
  _Atomic uint32_t seq;
  _Atomic int stop;
  _Atomic int seen;
  _Atomic uint32_t answered;  // the ticks answered: the oldest not yet answered
  _Atomic int64_t stamp_ns[MAX_TICKS];
  int64_t latency_ns[MAX_TICKS];
};

static void fail(const char *what) {
  perror(what);
  exit(1);
}

static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static void set_affinity(const cpu_set_t *s) {
  if (sched_setaffinity(0, sizeof *s, s) != 0) fail("wake_cost: sched_setaffinity");
}

static void pin(int cpu) {
  cpu_set_t s;
  CPU_ZERO(&s);
  CPU_SET(cpu, &s);
  set_affinity(&s);
}

static int by_value(const void *a, const void *b) {
  int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
  return (x > y) - (x < y);
}

static int json;         // --json: one JSON object instead of the markdown table
static int rows_printed;  // for the commas between JSON rows

// p50, p99 and max of n values, microseconds; n == 0 when there were none.
struct quantiles {
  int n;
  double p50, p99, max;
};

static struct quantiles quantiles(int64_t *v, int n) {  // sorts v
  struct quantiles q = {.n = n};
  if (n == 0) return q;
  qsort(v, n, sizeof *v, by_value);
  q.p50 = v[n / 2] / 1e3;
  q.p99 = v[(int)(n * 0.99)] / 1e3;
  q.max = v[n - 1] / 1e3;
  return q;
}

// The quantiles as a markdown cell ("p50 / p99 / max") or a JSON value.
static void format_quantiles(char *out, size_t len, struct quantiles q) {
  if (q.n == 0) {
    snprintf(out, len, json ? "null" : "-");
  } else if (json) {
    snprintf(out, len, "{\"p50\": %.3f, \"p99\": %.3f, \"max\": %.3f}", q.p50, q.p99, q.max);
  } else {
    snprintf(out, len, "%.2f / %.2f / %.1f", q.p50, q.p99, q.max);
  }
}

// Blocks until the mechanism says the waker went past tick `next` (returns 0), or the run is
// over (returns 1). A wait that fails for another reason than a signal or a changed word ends
// the child with an error, so that it never turns into a spin unnoticed.
static int wait_once(struct shared *sh, enum mech m, int sock, int efd, uint32_t next) {
  char buf[16];
  uint64_t count;
  for (;;) {
    if (atomic_load(&sh->stop)) return 1;
    long r;
    if (m == DGRAM) {
      r = recv(sock, buf, sizeof buf, 0);
    } else if (m == DGRAM_POLL) {
      struct pollfd p = {.fd = sock, .events = POLLIN};
      r = poll(&p, 1, -1);
      if (r > 0) r = recv(sock, buf, sizeof buf, MSG_DONTWAIT);
    } else if (m == EVENTFD) {
      r = read(efd, &count, sizeof count);
    } else if (m == FUTEX) {
      if (atomic_load(&sh->seq) > next) return 0;
      r = syscall(SYS_futex, &sh->seq, FUTEX_WAIT, next, NULL, NULL, 0);
      // woken (perhaps spuriously), or the word changed before the wait: look again
      if (r == 0 || errno == EAGAIN) continue;
    } else {
      while (atomic_load(&sh->seq) <= next && !atomic_load(&sh->stop)) {
      }
      return atomic_load(&sh->stop);
    }
    if (r >= 0) return 0;
    if (errno != EINTR) fail("wake_cost: the child's wait");
  }
}

// The child: wait, stamp each return against the oldest tick not yet answered, until told
// to stop.
static void waiter(struct shared *sh, enum mech m, int sock, int efd) {
  uint32_t next = 0;  // the oldest tick not yet answered
  while (wait_once(sh, m, sock, efd, next) == 0) {
    int64_t t = now_ns();
    uint32_t done = atomic_load(&sh->seq);
    if (done <= next) continue;  // a spurious return
    int i = atomic_load(&sh->seen);
    sh->latency_ns[i] = t - atomic_load(&sh->stamp_ns[next]);
    atomic_store(&sh->seen, i + 1);
    // a datagram answers one tick; the other waits answer every tick the waker has passed
    next = (m == DGRAM || m == DGRAM_POLL) ? next + 1 : done;
    atomic_store(&sh->answered, next);
  }
  _exit(0);
}

static void wake(struct shared *sh, enum mech m, int sock, int efd) {
  static const char one = 1;
  static const uint64_t inc = 1;
  if (m == DGRAM || m == DGRAM_POLL) {
    if (send(sock, &one, 1, 0) < 0) fail("wake_cost: send");  // blocks only on a full queue
  } else if (m == EVENTFD) {
    if (write(efd, &inc, sizeof inc) < 0) fail("wake_cost: write");
  } else if (m == FUTEX || m == FUTEX_IDLE) {
    syscall(SYS_futex, &sh->seq, FUTEX_WAKE, 1, NULL, NULL, 0);
  } else if (m == GETRUSAGE) {
    struct rusage r;
    getrusage(RUSAGE_THREAD, &r);
  }
}

static void add_ms(struct timespec *t, long ms) {
  t->tv_nsec += ms * 1000000;
  while (t->tv_nsec >= 1000000000) {
    t->tv_nsec -= 1000000000;
    t->tv_sec += 1;
  }
}

// Starts the child on `where` (a CPU set) and returns once it is about to block.
static pid_t start_child(struct shared *sh, enum mech m, int sock, int efd,
                         const cpu_set_t *where) {
  int ready[2];
  if (pipe(ready) != 0) fail("wake_cost: pipe");
  pid_t child = fork();
  if (child < 0) fail("wake_cost: fork");
  if (child == 0) {
    // The child inherits the waker's CPU and SCHED_FIFO: it is given normal priority and its
    // own place, and waits as a controller would. It dies with the waker.
    close(ready[0]);
    if (prctl(PR_SET_PDEATHSIG, SIGKILL) != 0) fail("wake_cost: prctl");
    struct sched_param normal = {.sched_priority = 0};
    if (sched_setscheduler(0, SCHED_OTHER, &normal) != 0) fail("wake_cost: sched_setscheduler");
    set_affinity(where);
    if (write(ready[1], "r", 1) != 1) _exit(1);
    waiter(sh, m, sock, efd);
  }
  close(ready[1]);  // so that a child that dies first ends the read
  char r;
  if (read(ready[0], &r, 1) != 1) {
    fprintf(stderr, "wake_cost: the waiting child did not start\n");
    exit(1);
  }
  close(ready[0]);
  return child;
}

// One row: the mechanism with the waiter on `where` (NULL: no waiter).
static void row(enum mech m, const cpu_set_t *where, const char *place, int ticks,
                int64_t *cost) {
  struct shared *sh =
      mmap(NULL, sizeof *sh, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (sh == MAP_FAILED) fail("wake_cost: mmap");
  int sv[2];
  if (socketpair(AF_UNIX, SOCK_DGRAM, 0, sv) != 0) fail("wake_cost: socketpair");
  int efd = eventfd(0, 0);
  if (efd < 0) fail("wake_cost: eventfd");
  pid_t child = where ? start_child(sh, m, sv[1], efd, where) : -1;
  close(sv[1]);  // the child's end: a send to a child that died then fails, it does not block
  int64_t row_start = now_ns();
  // The first deadline is 10 ms after the child said it is about to block.
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  add_ms(&next, 10);
  for (int i = 0; i < ticks; i++) {
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
    int64_t t0 = now_ns();
    atomic_store(&sh->stamp_ns[i], t0);
    atomic_store(&sh->seq, (uint32_t)i + 1);
    wake(sh, m, sv[0], efd);
    cost[i] = now_ns() - t0;
    add_ms(&next, 1);
  }
  // Up to 2 s (a host stall) for the child to answer the last ticks.
  for (int i = 0; child > 0 && i < 2000 && atomic_load(&sh->answered) < (uint32_t)ticks; i++) {
    add_ms(&next, 1);
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL);
  }
  int64_t row_ns = now_ns() - row_start;
  int seen = atomic_load(&sh->seen);
  uint32_t answered = atomic_load(&sh->answered);
  atomic_store(&sh->stop, 1);
  double child_cpu_pct = 0.0;
  if (child > 0) {
    int st;
    struct rusage ru;
    if (wait4(child, &st, WNOHANG, &ru) != 0) {
      fprintf(stderr, "wake_cost: the %s child ended before the row did\n", MECH_NAMES[m]);
      exit(1);
    }
    kill(child, SIGKILL);
    if (wait4(child, &st, 0, &ru) != child) fail("wake_cost: wait4");
    double cpu_ns = (ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1e9 +
                    (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e3;
    child_cpu_pct = 100.0 * cpu_ns / (double)row_ns;
  }
  char c[96], l[96];
  format_quantiles(c, sizeof c, quantiles(cost, ticks));
  format_quantiles(l, sizeof l, quantiles(sh->latency_ns, seen));
  if (json) {
    printf("%s\n    {\"mechanism\": \"%s\", \"waiter\": \"%s\", \"waker_cost_us\": %s, "
           "\"wake_latency_us\": %s, ",
           rows_printed++ ? "," : "", MECH_NAMES[m], place, c, l);
    if (child > 0) {
      printf("\"ticks_answered\": %u, \"returns\": %d, \"child_cpu_pct\": %.2f}", answered,
             seen, child_cpu_pct);
    } else {
      printf("\"ticks_answered\": null, \"returns\": null, \"child_cpu_pct\": null}");
    }
  } else if (child > 0) {
    printf("| %s | %s | %s | %s | %u of %d (%d returns) | %.1f |\n", MECH_NAMES[m], place, c, l,
           answered, ticks, seen, child_cpu_pct);
  } else {
    printf("| %s | %s | %s | - | 0 of %d | - |\n", MECH_NAMES[m], place, c, ticks);
  }
  fflush(stdout);
  close(sv[0]);
  close(efd);
  munmap(sh, sizeof *sh);
}

int main(int argc, char **argv) {
  int ticks = 3000, fifo = 1;
  for (int i = 1; i < argc; i++) {
    if (!strcmp(argv[i], "--ticks") && i + 1 < argc) {
      ticks = atoi(argv[++i]);
    } else if (!strcmp(argv[i], "--no-fifo")) {
      fifo = 0;
    } else if (!strcmp(argv[i], "--json")) {
      json = 1;
    } else {
      fprintf(stderr, "usage: %s [--ticks N] [--no-fifo] [--json]\nunknown argument: %s\n", argv[0],
              argv[i]);
      return 2;
    }
  }
  if (ticks < 1 || ticks > MAX_TICKS) {
    fprintf(stderr, "wake_cost: --ticks must be 1 to %d, got %d\n", MAX_TICKS, ticks);
    return 2;
  }
  cpu_set_t allowed;
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) fail("wake_cost: sched_getaffinity");
  int first = -1, last = -1;
  for (int c = 0; c < CPU_SETSIZE; c++) {
    if (CPU_ISSET(c, &allowed)) {
      if (first < 0) first = c;
      last = c;
    }
  }
  int cpus = CPU_COUNT(&allowed);
  pin(last);
  const char *prio = "normal priority (--no-fifo)";
  if (fifo) {
    struct sched_param p = {.sched_priority = 80};
    prio = sched_setscheduler(0, SCHED_FIFO, &p) == 0 ? "SCHED_FIFO 80"
                                                       : "normal priority (SCHED_FIFO refused)";
  }
  int64_t *cost = calloc(ticks, sizeof *cost);
  if (!cost) fail("wake_cost: calloc");
  if (json) {
    printf("{\"waker_cpu\": %d, \"cpus_allowed\": %d, \"priority\": \"%s\", \"ticks\": %d, "
           "\"rows\": [",
           last, cpus, prio, ticks);
  } else {
    printf("waker on CPU %d, %d CPUs allowed, %s, one wake every 1 ms, %d ticks a row\n\n", last,
           cpus, prio, ticks);
    printf("| mechanism | waiter | waker's cost p50 / p99 / max, us | wake latency p50 / p99 / "
           "max, us | ticks answered | child CPU %% |\n|---|---|---|---|---|---|\n");
  }
  cpu_set_t other, same;
  CPU_ZERO(&other);
  CPU_SET(first, &other);
  CPU_ZERO(&same);
  CPU_SET(last, &same);
  row(GETRUSAGE, NULL, "none", ticks, cost);
  row(FUTEX_IDLE, NULL, "none", ticks, cost);
  if (cpus > 1) row(SPIN, &other, "other CPU", ticks, cost);
  for (enum mech m = FUTEX; m <= DGRAM_POLL; m++) {
    if (cpus > 1) row(m, &other, "other CPU", ticks, cost);
    row(m, &same, "same CPU", ticks, cost);
    row(m, &allowed, "unpinned", ticks, cost);
  }
  if (json) printf("\n  ]\n}\n");
  return 0;
}
