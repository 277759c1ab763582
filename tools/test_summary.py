#!/usr/bin/python3
"""Sums up the three test tiers from their JUnit XML files and exits 1 on any failure.

catkin_test_results double-counts gtest 1.12 suites, so this counts <testcase> elements.
A tier with no test case, or a test file that left no result, counts as a failure.
"""
import argparse
import glob
import os
import sys
import xml.etree.ElementTree as ET

# rostest writes two files per .test: rostest-*.xml, with one case per test node that
# fails only if the node did not run or report, and rosunit-*.xml with the node's cases.
TIERS = (('gtest', ('gtest-*.xml',)), ('rostest', ('rostest-*.xml', 'rosunit-*.xml')),
         ('pytest', ('pytest-*.xml',)))


def count_cases(path, failures_only=False):
    """(passed, failed, skipped, failed case names) of one JUnit XML file."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        return 0, 1, 0, ['%s: unreadable result file (%s)' % (os.path.basename(path), err)]
    passed = failed = skipped = 0
    names = []
    # An error outside every test case (an import error, a crash in setUpClass) is
    # recorded on the suite only: it counts as one failure.
    suites = [root] if root.tag == 'testsuite' else list(root.iter('testsuite'))
    for suite in suites:
        case_errors = sum(1 for c in suite.iter('testcase')
                          if c.find('failure') is not None or c.find('error') is not None)
        declared = int(suite.get('errors', 0) or 0) + int(suite.get('failures', 0) or 0)
        if declared > case_errors:
            failed += declared - case_errors
            names.append('%s: %d error(s) outside any test case'
                         % (suite.get('name', '?'), declared - case_errors))
    for case in root.iter('testcase'):
        name = '%s.%s' % (case.get('classname', ''), case.get('name', ''))
        if case.find('failure') is not None or case.find('error') is not None:
            failed += 1
            names.append(name)
        elif case.find('skipped') is not None or case.get('status') == 'notrun' \
                or case.get('result') == 'skipped':
            skipped += 1
        elif not failures_only:
            passed += 1
    return passed, failed, skipped, names


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('results', help='folder of the JUnit XML files')
    parser.add_argument('--expect', nargs='*', default=[],
                        help='result file names that must exist')
    parser.add_argument('--rostests', type=int, default=0,
                        help='how many rostest-*.xml files there must be')
    args = parser.parse_args()
    total = [0, 0, 0]
    problems = []
    for expected in args.expect:
        if not os.path.exists(os.path.join(args.results, expected)):
            problems.append('%s: no result (the test did not run or crashed)' % expected)
            total[1] += 1
    found = len(glob.glob(os.path.join(args.results, 'rostest-*.xml')))
    if found < args.rostests:
        problems.append('rostest: %d of %d .test files left a result' % (found, args.rostests))
        total[1] += args.rostests - found
    print('%-8s %7s %7s %7s' % ('tier', 'passed', 'failed', 'skipped'))
    for tier, patterns in TIERS:
        counts = [0, 0, 0]
        paths = [(p, n == 0 and len(patterns) > 1) for n, pattern in enumerate(patterns)
                 for p in sorted(glob.glob(os.path.join(args.results, pattern)))]
        for path, failures_only in paths:
            passed, failed, skipped, names = count_cases(path, failures_only)
            if not failures_only and passed + failed + skipped == 0:
                # A test node that ran and reported nothing (an empty suite) hides a bug.
                failed, names = 1, ['no test case in the file']
            counts = [counts[0] + passed, counts[1] + failed, counts[2] + skipped]
            problems += ['%s: %s' % (os.path.basename(path), n) for n in names]
        if sum(counts) == 0:
            problems.append('%s: no test case ran' % tier)
            counts[1] += 1
        print('%-8s %7d %7d %7d' % (tier, counts[0], counts[1], counts[2]))
        total = [t + c for t, c in zip(total, counts)]
    for problem in problems:
        print('FAILED: ' + problem)
    print('%d passed, %d failed, %d skipped' % tuple(total))
    return 1 if total[1] else 0


if __name__ == '__main__':
    sys.exit(main())
