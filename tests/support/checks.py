"""One assertion of an integration script: `ok   WHAT` or `FAIL WHAT` (with
the tail of DETAIL, when given), and a count of the failures for its exit
code. Importing scripts read `checks.failures` at the end."""
failures = 0


def check(cond, what, detail=""):
    global failures
    print(("ok   " if cond else "FAIL ") + what + ("" if cond or not detail else "\n" + detail[-2000:]))
    failures += 0 if cond else 1
