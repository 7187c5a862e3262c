"""The harness: scenes, engines, campaigns, report, studies, the command line."""
